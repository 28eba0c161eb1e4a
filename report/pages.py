"""The results pages of ``docs/results/`` (all but the two written by ``report.policy_step`` and
``report.decision_rules``), built from committed JSON only, and their index.

``python -m report`` writes every page, these and those two (``--check``: compare only);
:func:`build` returns this module's pages as ``{file name: text}``.
"""

from __future__ import annotations

from report._format import f, load, machine, todo
from report._paths import FIGURES as FIG
from report._paths import RESULTS as RES
from report._paths import ROOT, find_result
from report.results_bc import bc_generalisation_section
from report.results_benchmarks import benchmarks_section, findings
from report.results_budget import budget_section
from report.results_calibration import calibration_section
from report.results_cost_features import contact_forces_section, cost_features_section
from report.results_drivers import (
    TRANSFER_FILES,
    ablation_section,
    conclusion_section,
    transfer_section,
)
from report.results_exact import exact_sections
from report.results_experts import (
    refill_probe_section,
    replay_section,
    sac_resume_section,
    shipped_experts_section,
)
from report.results_finite_mdp import section as finite_mdp_section
from report.results_obs_statistics import section as obs_statistics_section
from report.results_paper import SURFACE_FILES, bc_protocol_section, reward_surface_section
from report.results_paper import collect as collect_cells
from report.results_paper import section as paper_section
from report.results_speed import THROUGHPUT_FILES, occupancy_section, ot_section, throughput_section
from report.results_trap import five_seed_section
from report.results_trap import section as trap_section

#: The pages this module writes: file stem -> (title, what it answers).
PAGES = {
    "reproduction": ("Reproduction beside the paper",
                     "our normalised scores beside the paper's (Table 2, Fig. 2) and what TRPO reaches at our budget"),
    "reward_surfaces": ("Reward surfaces", "the paper's Fig. 3 method on our runs"),
    "drivers": ("What drives the result",
                "the one-demonstration benchmarks, stability and late collapse, the ablation grid and its "
                "computed reading"),
    "survival_trap": ("Humanoid's survival trap",
                      "why Humanoid WAIL falls to 15-step episodes: the absorbing state's input, not its cost"),
    "reward_transfer": ("Reward transfer",
                        "does a learned reward train a fresh policy (the paper's \"proper reward\" claim)"),
    "experts": ("Experts and data",
                "the shipped experts and demonstrations, resuming a SAC expert, replay files, what BC learns "
                "from the demonstrations"),
    "exact": ("The exact half",
              "exact apprenticeship routes, Theorem 4.1's schedules, tabular learners against N"),
    "halves_meet": ("The halves meet", "neural WAIL on a finite MDP against the exact solution"),
    "speed": ("Speed", "training throughput, exact W1 against POT / HiGHS / cvxpy, occupancy measures at scale"),
    "notebook_figures": ("Figures from the notebooks", "the figures the tutorials export"),
}
#: The pages of docs/results/ that other writers make: file stem -> (title, answers, commands).
OTHER_PAGES = {
    "decisions": ("The paper's claims, decided", "each claim of the paper's Sec. 5 per task: confirmed, "
                  "refuted or undecided, with budget, seeds and interval; every one-demonstration cell "
                  "on the expert's scale and on TRPO's", "`python -m report` (`report/decisions.py`)"),
    "policy_step": ("The policy step", "does our TRPO learn as much per sample as sb3-contrib's, and how fast is it",
                    "`python -m report`, or alone `python -m report.policy_step`"),
    "statistics": ("Statistics", "how the pages decide \"separated\" or \"undecided\" over a few seeds, "
                   "and how often each rule is wrong",
                   "`python -m report`, or alone `python -m report.decision_rules` (its JSON: "
                   "`python -m studies.decision_rules`)"),
}

SOURCES = ("Every number on this page is read from committed JSON by `python -m report` (`benchmarks/results/` "
           "for the timed benchmarks and the reproduction grids, `studies/{study}/` for the studies; each "
           "section names its file, the machine it ran on and the command that made it). Nothing here is "
           "typed in by hand; where a result does not exist yet the section says **TODO**.")
NOTES = {
    "speed": ("Timings are from a shared 2-core machine with other jobs running (each file records its load "
              "average where measured); compare ratios measured in the same process, not absolute times "
              "across files."),
    "notebook_figures": ("The figures exported from the tutorial notebooks are in [`figures/`](figures/) "
                         "(`nb0*.png`); they illustrate the notebooks and are regenerated by executing them."),
}


def relink(text: str) -> str:
    """The sections write links relative to ``docs/``; the pages live in ``docs/results/``."""
    return (text.replace("](../", "](../../").replace("](figures/", "](../figures/")
            .replace("](propositions.md", "](../propositions.md").replace("](api_map.md", "](../api_map.md"))


def top_level(text: str) -> str:
    """A page whose sections are all subsections (``###``) gets them one level up (``##``)."""
    lines = text.split("\n")
    if any(ln.startswith("## ") for ln in lines):
        return text
    return "\n".join(ln[1:] if ln.startswith("### ") else ln for ln in lines)


def header(name: str) -> str:
    title, _ = PAGES[name]
    note = f"\n\n{NOTES[name]}" if name in NOTES else ""
    return f"# {title}\n\n[← results](index.md)\n\n{SOURCES}{note}\n"


def index() -> str:
    """docs/results/index.md: one line per page."""
    rows = [f"| [{t}]({n}.md) | {a} | `python -m report` |" for n, (t, a) in PAGES.items()]
    rows += [f"| [{t}]({n}.md) | {a} | {c} |" for n, (t, a, c) in OTHER_PAGES.items()]
    return ("# Results\n\n[← documentation](../index.md)\n\n"
            "Every number on these pages is read from committed JSON by a generator; each page says which. "
            "`python -m report` writes them all (`--check`: exit 1 if one is out of date).\n\n"
            "| page | what it answers | generated by |\n|---|---|---|\n" + "\n".join(rows) + "\n")


def build() -> dict[str, str]:
    """Every page of this module and the index, ``{file name: text}``."""
    pages = {name: [] for name in PAGES}


    out = pages["drivers"]
    out.extend(benchmarks_section())
    out.extend(findings())
    out.extend(obs_statistics_section(f))

    # ---------------------------------------------------------------- ablations, transfer

    out.extend(ablation_section(load("ablation.json"), f, machine))
    if find_result("ablation.png").exists():
        out.append("![ablation cells, final normalised score](../studies/ablation/ablation.png)\n")
    out = pages["reward_transfer"]
    transfers = []  # (file, source set in a few words, result) of each that exists, for drivers
    for name, sources, what, label in TRANSFER_FILES:
        d = load(name)
        if d is not None:
            transfers.append((name, label, d))
        if d is None and name != "reward_transfer.json":
            continue  # a source set not run yet: no section (the first one says TODO)
        out.extend(transfer_section(d, f, machine, name, sources, what))
        png = name.replace(".json", ".png")
        if find_result(png).exists():
            out.append(f"![TRPO from scratch on frozen rewards](../studies/reward_transfer/{png})\n")
    out = pages["drivers"]
    out.extend(conclusion_section(load("ablation.json"), transfers, f))

    out = pages["reproduction"]
    # ---------------------------------------------------------------- ours beside the paper

    CELLS = collect_cells(RES)
    out.extend(paper_section(RES, ROOT, f, CELLS))
    if (ROOT / "docs" / "figures" / "fig2_ours_beside_paper.png").exists():
        out.append("**Fig. 2 beside ours** (`python -m report.results_paper`, drawn from the same files "
                   "and `report/paper_values.py`; dashed the paper, solid ours, filled markers the paper's "
                   "~50 pairs per trajectory, hollow all pairs; each side on its own normalised scale, ours at "
                   "the budgets of the table above):\n")
        out.append("![normalised score against demonstrations, ours beside the paper](figures/fig2_ours_beside_paper.png)\n")

    out.extend(budget_section(CELLS, f, RES))
    out.extend(calibration_section(f))
    out.extend(cost_features_section(f))
    out.extend(contact_forces_section(f))

    out = pages["survival_trap"]
    out.extend(trap_section(RES, f))
    out.extend(five_seed_section(f))
    out = pages["reward_surfaces"]
    out.extend(reward_surface_section([(n, load(n)) for n in SURFACE_FILES], ROOT, f, todo))

    out = pages["experts"]
    out.extend(shipped_experts_section(f, todo))

    out.extend(sac_resume_section(load("sac_resume.json"), f, todo))
    out.extend(refill_probe_section(load("sac_refill_probe.json"), f, todo))
    out.extend(replay_section(load("replay_sensitivity.json"), f, todo))

    out.append("\n## Demonstrations: what BC learns from them\n")
    out.extend(bc_protocol_section(load("bc_protocol.json"), RES, f))

    out.extend(bc_generalisation_section(load("bc_generalisation.json"), f))

    out = pages["speed"]
    out.extend(throughput_section({n: load(n) for n in THROUGHPUT_FILES.values()}))
    out.extend(ot_section(load("bench_ot.json")))
    out.extend(occupancy_section(load("occupancy.json")))

    out = pages["exact"]
    out.extend(exact_sections())

    out = pages["halves_meet"]
    # ---------------------------------------------------------------- the finite-MDP checks

    out.extend(finite_mdp_section(load("bench_finite_mdp.json"), f, machine, todo))

    out = pages["notebook_figures"]
    # ---------------------------------------------------------------- notebook figures
    out.append("\n## Figures from the notebooks\n")
    out.append("Exported from the executed tutorials (no numbers are quoted from them here; run the notebook to see "
               "its printed checks). Each PNG is the image output of the notebook cell whose metadata has "
               "`\"export\": \"<file name>\"`; executing the notebook (e.g. `jupyter nbconvert --to notebook --execute "
               "notebooks/NAME.ipynb`) and saving that output regenerates it.\n")
    caps = {
        "nb01_occupancy_heatmaps.png": "01 — occupancy measures of three policies on a gridworld",
        "nb01_monte_carlo.png": "01 — restart chain and discounted trajectories vs the exact ρ_π",
        "nb02_ipm_rewards.png": "02 — maximisers of TV, MMD and W1 as rewards",
        "nb02_geometry.png": "02 — IPMs as the supports separate; the rewards each offers",
        "nb03_psi_conjugate.png": "03 — ψ*(ρ_π − ρ_E) vs W_d on 20 policies",
        "nb03_off_B.png": "03 — ψ* on and off the Bellman polytope",
        "nb04_eps_limit.png": "04 — regularised OT value, rate and Lipschitz violation vs ε",
        "nb04_potentials.png": "04 — regularised potentials vs the exact Kantorovich potential",
        "nb05_saddle_point.png": "05 — expert, exact WAIL optimum and its saddle-point reward",
        "nb05_lambda_limit.png": "05 — λ → 0: WAIL and GAIL optima, GAIL's D* → 1/2",
        "nb05_learners.png": "05 — tabular learners vs N (small in-notebook sweep)",
        "nb06_reward_surface_tiny.png": "06 — reward surfaces on the expert PCA plane (CartPole, tiny budget)",
    }
    for name, cap in caps.items():
        if (FIG / name).exists():
            out.append(f"**{cap}**\n\n![{cap}](figures/{name})\n")

    texts = {f"{n}.md": relink(header(n) + "\n" + top_level("\n".join(lines).strip("\n").rstrip()) + "\n")
             for n, lines in pages.items()}
    return {"index.md": index(), **texts}
