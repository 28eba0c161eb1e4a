"""The exact half's page: the exact apprenticeship routes and Theorem 4.1's schedules
(``studies/thm41_schedules/``), the tabular learners against N (``studies/tabular_experiments/``)."""

from __future__ import annotations

from report._format import f, load, machine, todo
from report._paths import FIGURES as FIG
from report._paths import find_result


def exact_sections() -> list[str]:
    """Markdown lines of the exact-half page's sections, from their committed JSON."""
    out: list[str] = []
    # ---------------------------------------------------------------- theorem 4.1
    d = load("thm41_schedules.json")
    out.append("\n## Exact apprenticeship routes and Theorem 4.1 schedules\n")
    out.append("Command: `nice python -m studies.thm41_schedules`. File: `studies/thm41_schedules/thm41_schedules.json`. "
               "The interpretation is in [propositions.md](propositions.md).\n")
    if d is None:
        out.append(todo("Theorem 4.1", "python -m studies.thm41_schedules"))
    else:
        try:
            out.append(machine(d) + "\n")
            out.append("Three formulations of min −λH + W (primal exponential cone, reward player, RL∘IRL_ψ) on random MDPs:\n")
            out.append("| S | A | n | primal s | adversarial − primal | IRL_ψ − primal | certified duality gap | policy error adversarial | policy error RL∘IRL |")
            out.append("|---|---|---|---|---|---|---|---|---|")
            for r in d.get("routes", []):
                out.append(f"| {r['S']} | {r['A']} | {r['n']} | {f(r.get('primal_seconds'), 2)} | {f(r.get('objective_adversarial_minus_primal'))} | "
                           f"{f(r.get('objective_irl_minus_primal'))} | {f(r.get('certified_duality_gap'))} | {f(r.get('policy_adversarial_error'))} | {f(r.get('policy_rl_irl_error'))} |")
            out.append("\nTabular Algorithm 1 with exact measures under KL schedules δ_k (distance to the exact optimum in ℓ1; "
                       "the a-priori ball radius Σ√(2δ_k)/(1−γ) bounds how far the iterates can move):\n")
            out.append("| schedule | δ0 | Σ√δ_k < ∞ | iterations | ball radius | start distance | final distance | final W | paper-bound violations |")
            out.append("|---|---|---|---|---|---|---|---|---|")
            for r in d.get("schedules", []):
                dist = r.get("distance_to_optimum_l1", {})
                wd = r.get("wasserstein", {})
                last = max(dist, key=int) if dist else None
                out.append(f"| {r['schedule']}{'' if r.get('power') is None else ' p=' + f(r.get('power'), 1)} | {f(r.get('delta0'))} | {f(r.get('summable_sqrt'))} | "
                           f"{f(r.get('iterations'))} | {f(r.get('ball_radius_l1'))} | {f(r.get('start_distance_l1'))} | "
                           f"{f(dist.get(last)) if last else '—'} | {f(wd.get(last)) if last else '—'} | {f(r.get('paper_bound_violations'))} |")
            out.append("\nExact GAIL vs WAIL optima (`expert_greedy` as recorded in the file):\n")
            out.append("| expert greedy | λ | GAIL ‖ρ_G − ρ_E‖₁ | WAIL ‖ρ* − ρ_E‖₁ | GAIL cost spread on support | WAIL reward spread |")
            out.append("|---|---|---|---|---|---|")
            for r in d.get("gail_vs_wail", []):
                out.append(f"| {f(r.get('expert_greedy'), 2)} | {f(r.get('lambda'))} | {f(r.get('gail_distance_l1'))} | {f(r.get('wail_distance_l1'))} | "
                           f"{f(r.get('gail_cost_spread_on_support'))} | {f(r.get('wail_reward_spread'))} |")
            out.append("\nBias of the ε-regularised fixed point (exact-mode Algorithm 1):\n")
            out.append("| ε | reward steps | final ‖ρ − ρ*‖₁ | regularised optimum's distance to the exact one | final objective gap |")
            out.append("|---|---|---|---|---|")
            for r in d.get("epsilon_bias", []):
                out.append(f"| {f(r.get('epsilon'))} | {r.get('reward_steps')} | {f(r.get('final_distance_l1'))} | "
                           f"{f(r.get('regularized_optimum_distance_to_exact_l1'))} | {f(r.get('final_objective_gap'))} |")
        except Exception as e:
            out.append(f"> **TODO** — unexpected format ({e!r}); see the file.\n")

    # ---------------------------------------------------------------- tabular experiments
    d = load("tabular_scores.json")
    out.append("\n## Tabular learners vs number of demonstrations (the Fig. 2 / Fig. 3 analogue)\n")
    out.append("Command: `python -m studies.tabular_experiments --seeds 10`. File: `studies/tabular_experiments/tabular_scores.json`.\n")
    if d is None:
        part = find_result("tabular_scores.partial.json").exists()
        out.append(todo("the tabular experiments" + (" (only the in-progress checkpoint `tabular_scores.partial.json` exists; it is not quoted)" if part else ""),
                        "python -m studies.tabular_experiments --seeds 10"))
    else:
        try:
            out.append(machine(d) + "\n")
            tasks = d.get("scores") or d.get("tasks") or {}
            if isinstance(tasks, dict) and tasks:
                for task, rows in tasks.items():
                    out.append(f"\n**{task}** (normalised score, mean ± std over seeds):\n")
                    if isinstance(rows, dict):
                        Ns = next(iter(rows.values()))["N"]
                        out.append("| learner | " + " | ".join(f"N = {n}" for n in Ns) + " | wall time / fit (s) | env samples |")
                        out.append("|---|" + "---|" * (len(Ns) + 2))
                        for learner, v in rows.items():
                            cells = [f"{f(m, 2)} ± {f(sd, 2)}" for m, sd in zip(v["mean"], v["std"], strict=True)]
                            wt = f(float(sum(v["wall_time_s_mean"]) / len(v["wall_time_s_mean"])), 2)
                            out.append(f"| {learner} | " + " | ".join(cells) + f" | {wt} | {f(v['env_samples'][0])} |")
                out.append(f"\nSeeds: {len(d.get('seeds', []))}; whole script {f(d.get('total_wall_time_s'), 0)} s.\n")
                tr = d.get("reward_transfer") or {}
                if tr:
                    cols = list(next(iter(tr.values())).keys())
                    out.append("\n**Reward transfer** (re-plan with soft RL on each learned reward — or run the "
                               "learned policy as is — under changed dynamics; true normalised score, mean ± std):\n")
                    out.append("| setting | " + " | ".join(cols) + " |")
                    out.append("|---|" + "---|" * len(cols))
                    for key, row in tr.items():
                        out.append(f"| {key.replace('|', ', ')} | " + " | ".join(
                            f"{f(row[c]['mean'], 2)} ± {f(row[c]['std'], 2)}" for c in cols) + " |")
                ex = d.get("exact_wail_vs_apprenticeship") or {}
                if ex:
                    out.append("\n**Exact-mode WAIL vs `wasserstein_apprenticeship`** (objective −λH + W):\n")
                    out.append("| setting | WAIL objective | exact optimum | ‖ρ − ρ*‖₁ | WAIL score | optimum score |")
                    out.append("|---|---|---|---|---|---|")
                    for key, r in ex.items():
                        out.append(f"| {key.replace('|', ', ')} | {f(r['wail_objective'], 4)} | {f(r['optimum_objective'], 4)} | "
                                   f"{f(r['rho_l1_distance'], 3)} | {f(r['wail_score'], 3)} | {f(r['optimum_score'], 3)} |")
                out.append(
                    "\n*Finding.* In these tabular tasks sampled WAIL does **not** beat GAIL: it ties on the "
                    "gridworlds and trails on the Garnet and recovery tasks, and its sampled reward transfers "
                    "worse than GAIL's. The exact-mode WAIL reward and the exact W1 optimum do transfer "
                    "well (rows `WAIL-exact-reward`, `W1-optimum-reward`). Exact-mode WAIL approaches the exact "
                    "optimum as ε shrinks but does not land on it (the ε-regularised fixed point differs).\n")
            else:
                out.append("> The file's layout is not the one this page knows; read it directly.\n")
        except Exception as e:
            out.append(f"> **TODO** — unexpected format ({e!r}); read `tabular_scores.json` directly.\n")
    for name, cap in (("tabular_scores.png", "normalised score vs N (Fig. 2 analogue)"),
                      ("tabular_rewards.png", "WAIL potential vs GAIL −log D (Fig. 3 analogue)")):
        if (FIG / name).exists():
            out.append(f"\n![{cap}](figures/{name})\n")
    return out
