"""The experts-and-data page's subsection on BC's generalisation error (``python -m
studies.bc_generalisation``): the table per task and N and the computed reading."""

from __future__ import annotations

import report.paper_values as pv
from report.results_paper import _pairs

TITLE = ("Why BC needs far more pairs on HalfCheetah than on Hopper and Walker2d: its error off "
         "the kept pairs")


def _name(task: str) -> str:
    """The task's name as the paper's tables write it (``walker`` -> ``Walker2d``)."""
    return pv.PAPER_ENV_IDS[task].split("-")[0] if task in pv.PAPER_ENV_IDS else task


def _e(x, f) -> str:
    return "—" if x is None else f(x)


def bc_generalisation_section(doc: dict | None, f) -> list[str]:
    """The subsection: one table of every (task, k, N) cell, then the computed sentences."""
    if not doc or not doc.get("cells"):
        return []
    st = doc["settings"]
    out = [f"\n### {TITLE}\n",
           "`python -m studies.bc_generalisation` (`studies/bc_generalisation/bc_generalisation.json`) "
           "takes every committed finished BC run on the shipped (mean-action) demonstrations and "
           "measures how well its mean action predicts the expert's where it was not trained: the "
           "squared error of the clipped actions as a fraction of the expert's action variance "
           "(1 = no better than the expert's average action), on the pairs it was fitted on "
           "(*train*), on the skipped pairs of its N trajectories (*same traj.*, every-k-th runs "
           "only), on the shipped trajectories it did not get (*other traj.*, N < 25), and on the "
           f"states its own policy visits ({st['episodes']} deterministic episodes, labelled by the "
           "shipped expert's mean action: *own states*, the error in which compounding-error bounds "
           "for BC are stated, Ross and Bagnell 2010). *NN* predicts the held-out pairs by the "
           "action of the nearest kept state (states standardised): a route with no network in it, "
           "which says how much the expert's action varies between the kept pairs. Mean over "
           "seeds; score as in the tables above.\n",
           "| task | N | pairs | seeds | score | train | same traj. | other traj. | NN (same / other) "
           "| own states |",
           "|---" * 10 + "|"]
    for c in doc["cells"]:
        e, nn = c["errors"], c["nearest_neighbour"]
        out.append(f"| {_name(c['task'])} | {c['demos']} | {_pairs(c['subsample'])} | {c['seeds']} | "
                   f"{f(c['normalized_score'])} | {_e(e['train'], f)} | {_e(e['held_out_same'], f)} "
                   f"| {_e(e['held_out_other'], f)} | {_e(nn['held_out_same'], f)} / "
                   f"{_e(nn['held_out_other'], f)} | {_e(e['on_policy'], f)} |")
    out.extend(_reading(doc, f))
    return out


def _reading(doc: dict, f) -> list[str]:
    text = []
    lab = doc.get("label_check", {})
    if lab:
        text.append("The expert's mean action reproduces the shipped demonstration actions to "
                    f"{f(max(lab.values()))} (largest absolute difference over "
                    f"{', '.join(_name(t) for t in sorted(lab))}), so the *own states* labels are "
                    "the function the demonstrations hold.")
    cells = {(c["task"], c["subsample"], c["demos"]): c for c in doc["cells"]}
    k20 = {t: max(n for (tt, k, n) in cells if tt == t and k == 20)
           for (t, k, _) in cells if k == 20}
    if k20:
        parts = []
        for t in sorted(k20, key=lambda t: cells[(t, 20, k20[t])]["errors"]["held_out_same"]):
            c = cells[(t, 20, k20[t])]
            parts.append(f"{_name(t)} (N = {k20[t]}) {f(c['errors']['held_out_same'])}, NN "
                         f"{f(c['nearest_neighbour']['held_out_same'])}, score "
                         f"{f(c['normalized_score'])}")
        text.append("At the largest N of the paper's protocol the error on the skipped pairs is "
                    + "; ".join(parts) + ".")
        by_n = {}
        for (t, k, n), c in cells.items():
            if k == 20 and c["errors"]["held_out_same"] is not None:
                by_n.setdefault(t, []).append((n, c["errors"]["held_out_same"]))
        if len(by_n) > 1:
            text.append("Per task, the skipped-pair error against N: " + "; ".join(
                f"{_name(t)} " + ", ".join(f"{f(e)} ({n})" for n, e in sorted(v))
                for t, v in sorted(by_n.items())) + ".")
            # the hardest task at its largest N, against the other tasks' N of the nearest error
            hard = max(k20, key=lambda t: cells[(t, 20, k20[t])]["errors"]["held_out_same"])
            e_hard = cells[(hard, 20, k20[hard])]["errors"]["held_out_same"]
            near = []
            for t, v in sorted(by_n.items()):
                if t != hard:
                    n, e = min(v, key=lambda ne: abs(ne[1] - e_hard))
                    near.append(f"{_name(t)} at N = {n} ({f(e)}, score "
                                f"{f(cells[(t, 20, n)]['normalized_score'])})")
            text.append(f"{_name(hard)}'s error at N = {k20[hard]} ({f(e_hard)}) is nearest to "
                        + " and ".join(near) + ".")
    corr = doc.get("spearman_score_vs_on_policy_error", {})
    if "all" in corr:
        per = [f"{_name(t)} {f(v['on_policy'])} ({v['runs']} runs)" for t, v in sorted(corr.items())
               if t != "all"]
        text.append(f"Spearman's rank correlation of the score with the error on the policy's own "
                    f"states: {f(corr['all']['on_policy'])} over all {corr['all']['runs']} runs"
                    + (f"; per task {'; '.join(per)}" if per else "") + ".")
    k1 = sorted((t, n) for (t, k, n) in cells if k == 1)
    if k1:
        def k1_cell(t, n):
            c = cells[(t, 1, n)]
            other = c["errors"]["held_out_other"]
            return (f"{_name(t)} N = {n}: score {f(c['normalized_score'])}, "
                    + ("" if other is None else f"other-trajectory error {f(other)}, ")
                    + f"own-states error {f(c['errors']['on_policy'])}")
        text.append("With all pairs (k = 1): " + "; ".join(k1_cell(t, n) for t, n in k1) + ".")
    return ["\n" + " ".join(text) + "\n"] if text else []
