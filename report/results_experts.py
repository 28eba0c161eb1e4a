"""The experts-and-data page's sections: the shipped experts and demonstrations (their
``continuous/data/{task}/stats.json``), "Resuming a SAC expert", from
``studies/sac_resume/sac_resume.json`` (``python -m studies.sac_resume``), and "Why a
refilled resume collapses", from ``studies/sac_refill_probe/sac_refill_probe.json`` (``python -m
studies.sac_refill_probe``)."""

from __future__ import annotations

import json
from collections.abc import Callable

from report._paths import ROOT

TITLE = "Resuming a SAC expert"


def _evals(s: dict, f: Callable) -> str:
    return ", ".join(f(e[1], 0) for e in s["evals"]) or "—"


def _regained(r: dict, f: Callable) -> str:
    n = r.get("regained_train_return_after")
    if n is None:
        return "not within the run" if "regained_train_return_after" in r else "—"
    return "never fell" if n == 0 else f(n)


def _actions(r: dict) -> str:
    """How a resume's refill acted: "the policy" or "uniform random actions"."""
    a = r.get("refill_actions", "policy")
    return "the policy" if a == "policy" else f"{a} actions"


def sac_resume_section(d: dict | None, f: Callable, todo: Callable) -> list[str]:
    """Markdown lines: one row per measured resume (task, step, how the buffer came back, the
    evaluations and training return before and after), then what the rows show."""
    out = [f"\n### {TITLE}\n"]
    if d is None:
        return [*out, todo("the resume measurement",
                           "python -m studies.sac_resume scratch/experts/humanoid_sac")]
    out.append(
        "Command: `python -m studies.sac_resume RUN_DIR ...` (file `studies/sac_resume/sac_resume.json`). "
        "`checkpoint.pt` holds no replay buffer; a resume either loads `replay_buffer.pkl` (written at the "
        "stop since 2026-12-22) or refills the buffer with `refill_steps` steps of the current policy "
        "and no updates (`continuous.experts.sac`). Per resume: the 10-episode evaluations of the "
        "deterministic policy (every 10k steps) in the window before the resume and in the same window "
        "after its refill (cut at the next resume), the training return (the stochastic policy's "
        "last 100 episodes, the refill's among them at first) at the last row of each window, and how many "
        "training steps after the refill the training return, once below its value at the resume, took to "
        "come back to it.\n")
    out.append("| task | resume at step | replay buffer | window (steps) | evaluations before | evaluations after | "
               "training return before → after | training steps until it is back |")
    out.append("|---|---|---|---|---|---|---|---|")
    for r in d["resumes"]:
        b, a = r["before"], r["after"]
        cut = " (cut by the next resume)" if r.get("after_cut_by_next_resume") else ""
        how = "" if r["replay_buffer"] == "restored" else (
            f", {f(r['refill_steps'])} refill steps of {_actions(r)}")
        out.append(f"| {r['env_id']} | {f(r['at_step'])} | {r['replay_buffer']}{how} | "
                   f"{f(r['window'])} | {_evals(b, f)} (mean {f(b['eval_mean'], 0)}) | "
                   f"{_evals(a, f)} (mean {f(a['eval_mean'], 0)}){cut} | "
                   f"{f(b['train_return_last'], 0)} → {f(a['train_return_last'], 0)} | "
                   f"{_regained(r, f)} |")
    out.append("")
    noisy = [r for r in d["resumes"] if len(r.get("during_refill", {}).get("evals", [])) >= 5]
    for r in noisy:
        ev = [e[1] for e in r["during_refill"]["evals"]]
        out.append(f"How noisy one evaluation is: the {r['env_id']} policy of step {f(r['at_step'])}, not updated "
                   f"during its {f(r['refill_steps'])}-step refill, was evaluated {len(ev)} times there and scored "
                   f"{f(min(ev), 0)} to {f(max(ev), 0)} (mean {f(sum(ev) / len(ev), 0)}).")
    if noisy:
        out.append("")
    return out


PROBE_TITLE = "Why a refilled resume collapses"
#: What each variant of studies.sac_refill_probe does, as the table says it.
PROBE_LABELS = {
    "policy": "R steps of the policy; standard updates (what a resume does)",
    "policy_noise": "the policy + per-episode Gaussian noise, sigma ~ U[0, 0.5]",
    "older_actors": "R/2 from older actors of the run, R/2 the policy",
    "uniform_quarter": "R/4 uniform random actions, 3R/4 the policy",
    "policy_large": "8R steps of the policy",
    "frozen_critic": "R policy steps; actor and alpha updates only (critic, targets frozen)",
    "critic_warmup": "R policy steps; critic-only updates, then standard",
    "lr_x0.1": "R policy steps; all learning rates x 0.1",
    "restored": "the buffer the run had (replay_buffer.pkl); standard updates",
    "saved_sample": "R/5 drawn from the run's buffer + R policy steps",
}
#: Variants that fill a fresh buffer and then make standard updates (the "any fresh fill" claim).
#: A return below this fraction of the checkpoint's evaluation counts as a fall in the reading.
FALL = 0.6
FRESH_STANDARD = ("policy", "policy_noise", "older_actors", "uniform_quarter", "policy_large")


def _rows(r: dict, f: Callable) -> str:
    return ", ".join(f"{f(x['return'], 0)} ({f(x['length'], 0)})" for x in r["rows"])


def refill_probe_section(d: dict | None, f: Callable, todo: Callable) -> list[str]:
    """Markdown lines: per checkpoint, one row per variant of ``studies.sac_refill_probe``
    (what filled the buffer, the evaluations after 0 / ... updates, how far critic and actor
    moved, the mean critic loss of the last updates), then what the rows show, computed from
    them."""
    out = [f"\n### {PROBE_TITLE}\n"]
    if d is None or not d.get("records"):
        return [*out, todo("the refill probe", "python -m studies.sac_refill_probe RUN_DIR")]
    out.append(
        "Command: `python -m studies.sac_refill_probe RUN_DIR [--older CK.pt ...] [--saved-buffer "
        "replay_buffer.pkl]` (file `studies/sac_refill_probe/sac_refill_probe.json`). From one checkpoint, each "
        "variant fills a fresh buffer without updates (R transitions unless it says otherwise), then makes "
        "gradient updates with no environment steps in between (stable-baselines3's `SAC.train`), and "
        "evaluates the deterministic policy (the same seeds in every variant) after 0 and more updates. "
        "`critic / actor moved`: L2 distance of all their weights from the checkpoint's after the last "
        "update.\n")
    groups: dict = {}
    for r in d["records"]:
        groups.setdefault((r["env_id"], r["checkpoint_step"]), []).append(r)
    for (env, step), recs in sorted(groups.items()):
        recs = sorted(recs, key=lambda r: list(PROBE_LABELS).index(r["variant"])
                      if r["variant"] in PROBE_LABELS else 99)
        r0 = recs[0]
        counts = " / ".join(f(x["updates"]) for x in r0["rows"])
        out.append(f"{env}, checkpoint of step {f(step)}, R = {f(r0['refill'])}, "
                   f"{r0['eval_episodes']} evaluation episodes:\n")
        out.append(f"| variant | what | transitions | return (length) after {counts} updates | "
                   "critic / actor moved | critic loss, last updates |")
        out.append("|---|---|---|---|---|---|")
        for r in recs:
            last = r["rows"][-1]
            out.append(f"| `{r['variant']}` | {PROBE_LABELS.get(r['variant'], '?')} | "
                       f"{f(r['fill']['transitions'])} | {_rows(r, f)} | "
                       f"{f(last['critic_moved'], 1)} / {f(last['actor_moved'], 1)} | "
                       f"{f(last['critic_loss'], 1)} |")
        out.append("")
        out.extend(_probe_reading(recs, f))
    return out


def _after(r: dict, k: int) -> float | None:
    return next((x["return"] for x in r["rows"] if x["updates"] == k), None)


def _probe_reading(recs: list[dict], f: Callable) -> list[str]:
    """Sentences computed from one checkpoint's records."""
    by = {r["variant"]: r for r in recs}
    start = recs[0]["rows"][0]["return"]
    k1 = recs[0]["rows"][1]["updates"] if len(recs[0]["rows"]) > 1 else None
    lines = []
    fresh = [by[v] for v in FRESH_STANDARD if v in by]
    if fresh and k1 is not None:
        vals = [_after(r, k1) for r in fresh]
        ratios = [v / start for v in vals]
        names = ", ".join(f"`{r['variant']}`" for r in fresh)
        if len(fresh) == 1:
            lines.append(f"A fresh fill followed by standard updates ({names}) takes the evaluation "
                         f"from {f(start, 0)} to {f(vals[0], 0)} after {f(k1)} updates "
                         f"({f(ratios[0], 2)} of it).")
        else:
            falls = sum(x < FALL for x in ratios)
            lines.append(
                f"The fresh fills followed by standard updates ({names}) take the evaluation from "
                f"{f(start, 0)} to {f(min(vals), 0)}–{f(max(vals), 0)} after {f(k1)} updates "
                f"({f(min(ratios), 2)}–{f(max(ratios), 2)} of it): "
                + (f"all {len(fresh)} fall below {FALL} of the start, whatever the size of the fresh "
                   "buffer or what acted in it." if falls == len(fresh) else
                   f"{falls} of {len(fresh)} fall below {FALL} of the start."))
    for name, text in (("frozen_critic", "with the critic frozen (the actor trained against the "
                        "checkpoint's critic on the fresh states)"),
                       ("critic_warmup", "after critic-only updates (which leave the policy as it "
                        "was), once the actor updates too"),
                       ("lr_x0.1", "at a tenth of the learning rates"),
                       ("restored", "on the buffer the run had"),
                       ("saved_sample", "with a fifth of the fill drawn from the run's own buffer")):
        r = by.get(name)
        if r is None:
            continue
        rets = [x["return"] for x in r["rows"][1:]]
        lines.append(f"{text[0].upper()}{text[1:]}: {', '.join(f(x, 0) for x in rets)} "
                     f"(lowest {f(min(rets) / start, 2)} of the start).")
    crit = [r for r in recs if r["variant"] in ("policy", "frozen_critic")]
    logged = recs[0].get("logged_before_checkpoint")
    if len(crit) == 2 and logged:
        loss = {r["variant"]: r["rows"][1]["critic_loss"] for r in crit}
        lines.append(f"The checkpoint's critic, not updated, has a mean TD loss of "
                     f"{f(loss['frozen_critic'], 0)} on the fresh buffer (`frozen_critic`, first "
                     f"{f(k1)} updates), against {f(logged['critic_loss'], 0)} on its own buffer in the "
                     f"run's last log row before the checkpoint (step {f(logged['steps'])}; one "
                     f"minibatch's loss, so a noisy reference): it fits the data it was trained on "
                     f"better than new data of the same policy; trained on the fresh buffer, it moves "
                     f"(`policy`: mean loss {f(loss['policy'], 0)} over the first {f(k1)} updates).")
    return [" ".join(lines), ""] if lines else []


REPLAY_TITLE = "Replay files: why Humanoid's demonstrations rebuild bit for bit or not at all"


def replay_section(d: dict | None, f: Callable, todo: Callable) -> list[str]:
    """Markdown lines from ``studies/replay_sensitivity/replay_sensitivity.json``: per task and
    perturbation, how an open-loop replay of the recorded actions drifts (worst trajectory),
    then what the rows show, computed from them."""
    out = [f"\n### {REPLAY_TITLE}\n"]
    if d is None or not d.get("records"):
        return [*out, todo("the replay sensitivity", "python -m studies.replay_sensitivity")]
    out.append(
        "Humanoid-v5's 25 demonstrations would be a 25 MB `demos.npz`; they ship as "
        "`continuous/data/humanoid/demos.replay.npz` (1.6 MB: reset seeds, actions, rewards and a SHA-256 "
        "digest per trajectory), which `load_demos` rebuilds by stepping the env (`continuous/demos/replay.py`) "
        "and refuses unless every digest matches. Why a digest and not a tolerance: command "
        "`python -m studies.replay_sensitivity --env TASK` (file `studies/replay_sensitivity/replay_sensitivity.json`) "
        "replays the first shipped trajectories open loop after adding ε to every initial joint velocity. "
        "Per task and ε, over its trajectories: the replayed / recorded episode length and return (smallest "
        "ratio), the largest relative observation deviation max_t ‖o_t − o_t^rec‖∞ / (1 + ‖o_t^rec‖∞), and the "
        "first step it exceeds 1e-3 (earliest).\n")
    out.append("| task | demos exported | replayed with mujoco | ε | length replayed / recorded | "
               "return replayed / recorded | largest deviation | first step > 1e-3 |")
    out.append("|---|---|---|---|---|---|---|---|")
    groups: dict = {}
    for r in d["records"]:
        groups.setdefault((r["env_id"], r["mujoco"], r["eps"]), []).append(r)
    exact: dict = {}
    for (env, mj, eps), rs in sorted(groups.items()):
        lr = min(r["replay_length"] / r["recorded_length"] for r in rs)
        rr = min(r["replay_return"] / r["recorded_return"] for r in rs)
        dev = max(r["max_deviation"] for r in rs)
        first = [r["first_step_above_1e-3"] for r in rs if r["first_step_above_1e-3"] is not None]
        created = (rs[0].get("demos_created") or "")[:10]
        out.append(f"| {env} | {created} | {mj} | {eps:g} | {f(lr, 3)} | {f(rr, 3)} | {dev:.3g} | "
                   f"{min(first) if first else '—'} |")
        if eps == 0:
            exact.setdefault(env, {})[mj] = (dev == 0, dev, rr)
    out.append("")
    out.append("Reading (ε = 0 is the replay the loader does): "
               + "; ".join(f"{env} replays exactly with mujoco "
                           + (", ".join(v for v, (ok, _, _) in sorted(vs.items()) if ok) or "none of these")
                           + ("" if all(ok for ok, _, _ in vs.values()) else " and not with " + ", ".join(
                               f"{v} (largest deviation {dev:.2g}, return ratio {rr:.3f})"
                               for v, (ok, dev, rr) in sorted(vs.items()) if not ok))
                           for env, vs in sorted(exact.items())) + ". "
               "A simulator release can change the last bits of a step, and that is exactly the perturbation the "
               "ε > 0 rows measure: 1e-12 on the initial velocities, invisible in the stored float32 observations, "
               "grows until the replay is another trajectory, so a tolerance on the rebuilt observations would "
               "accept a replay that has already left the demonstration. Hence the digest: a load gives the "
               "recorded arrays or an error that names the first step whose reward differs and says how to "
               "regenerate the demonstrations on that build (`python -m continuous.demos from-expert --env "
               "humanoid --out demos.npz`). Only Humanoid ships a replay file (the others keep their full "
               "`demos.npz`), and the test extra allows the mujoco versions measured exact for it here.")
    out.append("")
    return out


def shipped_experts_section(f: Callable, todo: Callable) -> list[str]:
    """The shipped experts and demonstrations: one row per ``continuous/data/{task}/stats.json``
    (expert and random returns, how the expert was made, the demos, the published references)."""
    out: list[str] = []
    out.append("\n## Shipped experts and demonstrations\n")
    out.append("Files: `continuous/data/{task}/stats.json` (written by `python -m continuous.expert --env TASK --replace-shipped` "
               "(with `--learner sac` for the SAC experts), "
               "which also writes `expert_policy.pt` and `demos.npz`; Humanoid's demos ship as `demos.replay.npz`, below). Returns are over 50 episodes of the "
               "deterministic expert (the mean action) and of a uniform-random policy; the published references are "
               "the paper's table (gym v2 tasks; its MuJoCo episodes last 2000 steps) and TD3 after 1M steps "
               "(Fujimoto et al. 2018, 1000-step episodes, the horizon used here); finite-garnet's are over 1000 "
               "episodes of its stochastic exact expert (its `stats.json` also has the exact returns).\n")
    rows = []
    for sp in sorted((ROOT / "continuous" / "data").glob("*/stats.json")):
        st = json.loads(sp.read_text())
        er, rr, pub = st.get("expert_return", {}), st.get("random_return", {}), st.get("published", {})
        how = ("**scripted** controller, not trained (reason in `stats.json`)") if st.get("scripted") else (
            "**exact** soft-optimal policy (`wail_ref.soft_value_iteration`), not trained") if st.get("exact") else (
            f"{st.get('learner', 'TRPO')}, {f(st.get('training_steps_total'))} steps"
            + (f" (policy after {f(st.get('policy_steps'))})" if st.get("policy_steps") not in (None, st.get("training_steps_total")) else "")
            + ("" if st.get("training_finished", True) else ", stopped early"))
        dm = st.get("demos", {})
        rows.append(f"| {st.get('env_id')} | {f(er.get('mean'), 1)} ± {f(er.get('std'), 1)} | {f(er.get('mean_length'), 0)} | "
                    f"{f(rr.get('mean'), 1)} ± {f(rr.get('std'), 1)} | {how} | {dm.get('n_trajectories', '—')} | "
                    f"{f(pub.get('paper_expert'), 1)} / {f(pub.get('paper_random'), 1)} | {f(pub.get('td3_1M'), 1)} |")
    if rows:
        out.append("| task | expert return | mean episode length | random return | how | demos | paper expert / random | TD3 1M |")
        out.append("|---|---|---|---|---|---|---|---|")
        out.extend(rows)
        out.append("")
    else:
        out.append(todo("the shipped experts", "python -m continuous.expert --env hopper --replace-shipped"))
    return out
