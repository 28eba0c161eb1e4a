"""``report.results_drivers``: the computed sentences of the "what drives the result" sections."""

from __future__ import annotations

from report._format import f
from report.results_drivers import _verdict, reacher_section


def test_verdict_is_the_statistics_verdict():
    up = [1.0, 1.1, 1.2, 1.3, 1.4]
    down = [0.0, 0.1, 0.2, 0.3, 0.4]
    assert _verdict(up, down, "up", "down", "same") == "up by 1.000"  # 5 vs 5, all apart
    assert _verdict(down, up, "up", "down", "same") == "down by 1.000"
    # 3 seeds against 3 never decide (the exact Mann-Whitney test's smallest p is 0.1), however
    # far apart: what the earlier screen called "separable" here is undecided
    assert _verdict([1.0, 1.1, 1.2], [0.0, 0.1, 0.2], "up", "down", "same") == "same"
    assert _verdict([0.0, 0.2], [0.1, 0.1], "up", "down", "same") == "same"
    assert _verdict([0.5], [0.0, 0.0], "up", "down", "same") == "too few seeds to compare yet"


def _probe(score, ret, ctrl, own, demo, sat=0.0):
    return {"normalized_score": score, "return_mean": ret, "control_part_mean": ctrl,
            "distance_part_mean": ret - ctrl, "saturated_fraction": sat,
            "dist_to_own_target_mean": own, "dist_to_demo_target_mean": demo}


def test_reacher_section_counts_from_the_file():
    d = {"episodes": 5, "reward_control_weight": 1.0, "demo_control_part": -0.5,
         "expert": _probe(None, -4.0, -0.5, 0.07, 0.2),
         "runs": [{"algo": "bc", "seed": 0, **_probe(0.8, -11.0, -0.4, 0.2, 0.09)},
                  {"algo": "wail", "seed": 2, **_probe(-1.0, -80.0, -70.0, 0.19, 0.2, 0.6)},
                  {"algo": "gail", "seed": 1, **_probe(-0.1, -45.0, -5.0, 0.3, 0.1)}]}
    text = "\n".join(reacher_section(d, f))
    assert "2 of 3 learned policies are nearer the **demo's** target" in text  # bc, gail
    # two runs below zero, only wail's loses more on control (-70) than on distance (-10)
    assert "1 of the 2 runs below zero lose it on the control term" in text
    assert "WAIL seed 2: control -70.0 of -80.0" in text and "GAIL seed 1: control" not in text
    assert "TODO" in reacher_section(None, f)[0]


def test_conclusion_claims_only_what_its_verdicts_say():
    from report.results_drivers import conclusion_section

    def cell(task, label, scores):
        return {"task": task, "label": label, "runs": [{"final": x} for x in scores]}

    d = {"cells": [cell("walker", "WAIL, absorbing cost 1x (default)", [0.9, 0.95, 0.85, 0.88, 0.91]),
                   cell("walker", "WAIL, absorbing off", [0.05, 0.02, 0.06, 0.03, 0.04]),
                   cell("walker", "GAIL, absorbing on (default)", [0.8, 1.0, 0.95, 0.9, 0.85]),
                   cell("walker", "GAIL, absorbing off", [0.92, 0.97, 0.9, 0.83, 0.96]),
                   cell("hopper", "WAIL, absorbing cost 1x (default)", [0.9, 0.95, 1.0, 0.97, 0.93]),
                   cell("hopper", "GAIL, absorbing on (default)", [0.5, 0.9, 1.0, 0.96, 0.7])]}
    text = "\n".join(conclusion_section(d, [], f))
    assert "Absorbing states are what lets WAIL work" in text
    assert "GAIL does not need them" in text and "**So:**" in text
    # WAIL far ahead of GAIL on walker: no "nothing shows WAIL ahead" claim
    d["cells"][2] = cell("walker", "GAIL, absorbing on (default)", [0.1, 0.12, 0.11, 0.13, 0.14])
    text = "\n".join(conclusion_section(d, [], f))
    assert "**So:**" not in text and "(higher by" in text
    # the same cells with 3 seeds decide nothing: no claim, the separation is listed instead
    for c in d["cells"]:
        c["runs"] = c["runs"][:3]
    text = "\n".join(conclusion_section(d, [], f))
    assert "Absorbing states are what lets WAIL work" not in text and "(higher by" not in text
    assert "every seed of one cell lies beyond every seed of the other" in text
    assert "absorbing states, WAIL on walker, 0.043 against 0.900" in text
    assert conclusion_section(None, [], f) == []


def test_reward_lr_claim_counts_lost_policies_from_the_runs():
    from report.results_drivers import conclusion_section

    def cell(task, label, runs):
        return {"task": task, "label": label, "runs": runs}

    default = [{"seed": i, "final": x, "best_monitored": 1.0} for i, x in enumerate((0.7, 1.0, 0.99))]
    lr = [{"seed": 0, "final": 1.0, "best_monitored": 1.01},
          {"seed": 1, "final": 0.8, "best_monitored": 1.0},
          {"seed": 2, "final": 0.97, "best_monitored": 0.99}]
    d = {"cells": [cell("walker", "WAIL, absorbing cost 1x (default)", default),
                   cell("walker", "WAIL, reward lr 1e-4", lr)]}
    text = "\n".join(conclusion_section(d, [], f))
    assert "**A smaller reward learning rate (1e-4)**" in text
    assert "walker 0.923 against 0.897 at 3e-4 (undecided)" in text
    assert "1 of 3 at 1e-4 (walker seed 1 0.800 after 1.000)" in text
    assert "1 of 3 at 3e-4 (walker seed 0 0.700 after 1.000)" in text
    d["cells"][1]["runs"] = lr[:1]  # one seed: no claim
    assert "smaller reward learning rate" not in "\n".join(conclusion_section(d, [], f))


def _transfer(task_scores: dict) -> dict:
    return {"cells": [{"task": t, "reward": r, "n": len(v), "runs": [{"seed": i, "final": x} for i, x in enumerate(v)],
                       "final_mean": sum(v) / len(v)} for (t, r), v in task_scores.items()]}


def test_conclusion_reads_every_transfer_set_against_survival_and_gail():
    from report.results_drivers import TRANSFER_FILES, conclusion_section

    old = _transfer({("hopper", "wail"): [0.3, 0.9, 0.3], ("hopper", "survival"): [0.28, 0.29, 0.28]})
    new = _transfer({("walker", "wail"): [0.5, 0.6, 0.55, 0.52, 0.58],
                     ("walker", "survival"): [0.2, 0.21, 0.19, 0.2, 0.22],
                     ("walker", "gail"): [0.3, 0.8, 0.1, 0.6, 0.05]})
    d = {"cells": []}
    names = [name for name, *_ in TRANSFER_FILES]
    labels = [label for *_, label in TRANSFER_FILES]
    text = "\n".join(conclusion_section(d, [(names[0], labels[0], old),
                                            (names[1], labels[1], new)], f))
    # 3 seeds against 3 cannot be decided; 5 apart from 5 is; 5 overlapping 5 is not
    assert f"({labels[0]}, 3 seeds), hopper scores 0.500: undecided against the survival-only " \
           "reward (0.283)" in text
    assert f"({labels[1]}, 5 seeds), walker scores 0.550: above the survival-only reward (0.204) " \
           "by 0.346; undecided against frozen GAIL (0.370)" in text
    # without the first set the newer one is still read
    text = "\n".join(conclusion_section(d, [(names[1], labels[1], new)], f))
    assert f"({labels[1]}, 5 seeds), walker" in text and labels[0] not in text


def test_transfer_section_compares_frozen_wail_with_frozen_gail():
    from report.results_drivers import transfer_section

    d = _transfer({("walker", "wail"): [0.5, 0.6, 0.55, 0.52, 0.58],
                   ("walker", "survival"): [0.2, 0.21, 0.19, 0.2, 0.22],
                   ("walker", "gail"): [0.1, 0.05, 0.0, 0.12, 0.08]})
    for c in d["cells"]:
        c.update(final_std=0.0, source_mean=None)
    d.update(policy_init="random (no BC)", steps=1000)
    text = "\n".join(transfer_section(d, f, lambda _: "machine", "x.json", "paper_protocol"))
    assert "walker, frozen WAIL 0.550 against frozen GAIL 0.070: above frozen GAIL by 0.480" in text
    assert "walker, frozen GAIL: 0.070, below survival-only by 0.134" in text
