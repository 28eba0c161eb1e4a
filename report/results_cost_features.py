"""The reproduction page's subsection on what the WAIL ground cost sees: each observation
group's share of the squared ground cost between expert and policy samples over a run
(``studies/cost_feature_groups.py``, runs trained with ``--log-cost-shares``)."""

from __future__ import annotations

from report._format import load

TITLE = "What the ground cost sees: each feature group's share of the cost"


def cost_features_section(f) -> list[str]:
    """Markdown lines: per run and feature group, the group's share of the features and its
    mean share of the squared ground cost over the first tenth, the last tenth and all of the
    run's iterations."""
    d = load("cost_feature_groups.json")
    out = [f"### {TITLE}\n"]
    if d is None or not d.get("runs"):
        out.append("> **TODO** — no run with `--log-cost-shares` is committed yet: train one "
                   "(e.g. `python -m continuous.train --env ant --algo wail --demo-subsample 20 "
                   "--log-cost-shares`), then `python -m studies.cost_feature_groups RUN_DIR`.\n")
        return out
    out.append(
        "Command: `python -m studies.cost_feature_groups RUN_DIR ...` (file "
        "`studies/cost_feature_groups/cost_feature_groups.json`; runs in "
        "`studies/cost_feature_groups/cost_shares_runs/`). Each iteration of a run trained with "
        "`--log-cost-shares` logs, for every feature group g of the ground cost's input (the "
        "task's observation groups, `continuous/obs_groups.py`, and the actions), "
        "share_g = Σ_{k∈g} S_k / Σ_k S_k with S_k = Σ_{i,j} (x̃_ik − ỹ_jk)², the standardised "
        "squared distances between the last reward minibatch's real policy and real expert "
        "samples: the part of the squared ground cost that the group carries. A group's share of "
        "the features is its number of coordinates over all of them, the share it would carry if "
        "every coordinate differed alike. The runs change no training number (monitoring only).\n")
    out.append("| run | score | group | coordinates | share of the features | share of the cost, "
               "first tenth | last tenth | whole run |")
    out.append("|---|---|---|---|---|---|---|---|")
    for r in d["runs"]:
        name = (f"{r['env_id']} {r['algo'].upper()} seed {r['seed']}, k = {r['demo_subsample']}"
                + (f", cost sees {r['cost_obs_groups']}" if r.get("cost_obs_groups") else ""))
        for i, (g, s) in enumerate(r["summary"].items()):
            out.append(f"| {name if i == 0 else '〃'} | "
                       f"{f(r.get('normalized_score')) if i == 0 else ''} | {g} | "
                       f"{f(s['features'])} | {f(s['feature_share'])} | {f(s['first_tenth'])} | "
                       f"{f(s['last_tenth'])} | {f(s['all'])} |")
    out.append("\n![each group's share of the ground cost over the run]"
               "(../studies/cost_feature_groups/cost_feature_groups.png)\n")
    return out
