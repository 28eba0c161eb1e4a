"""Refactors and speed-ups of the training loop keep its numbers: a fixed-seed 3-iteration WAIL
and GAIL run on Hopper reproduces, bit for bit, the metrics recorded in
``tests/data/training_metrics.json``.

The file was written by an earlier version of the code (the one before a change that must not
alter numerics), with every setting given explicitly below so that a change of a *default* does
not touch it. Wall-clock keys (``time/...``) are left out. To record a new reference after a
change that is *meant* to alter the numbers (say why in the commit)::

    python -m tests.test_training_bit_identity
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from continuous.train import TrainConfig, train

REFERENCE = Path(__file__).resolve().parent / "data" / "training_metrics.json"

#: Every TRPO and reward setting explicit (defaults may change; this reference must not).
SETTINGS = dict(env="hopper", demos=1, seed=3, steps=3 * 4 * 64, n_envs=4, steps_per_env=64,
                gamma=0.99, lam=0.97, max_kl=0.02, damping=0.1, cg_iters=10, fvp_stride=5,
                vf_lr=1e-3, vf_epochs=10, vf_minibatch=256, log_std_init=-0.5,
                entropy_weight=0.0, epsilon=0.01, reward_lr=3e-4, reward_steps=5,
                reward_minibatch=128, standardize=True, bc_init_epochs=5, eval_episodes=2,
                demo_subsample=20, w1_every=1, obs_norm_preserve=True, progress=False)


def run_metrics(algo: str, out: Path, **over) -> list[dict]:
    """The metrics lines of a fresh run of ``algo`` with :data:`SETTINGS` (and ``over``),
    without ``time/``."""
    res = train(TrainConfig(algo=algo, out=str(out), **(SETTINGS | over)))
    rows = [json.loads(ln) for ln in
            (Path(res["run_dir"]) / "metrics.jsonl").read_text().splitlines()]
    rows = [{k: v for k, v in r.items() if not k.startswith("time/")} for r in rows]
    rows.append({"final": {k: res[k] for k in ("eval_return_mean", "eval_return_std",
                                               "steps", "iterations")}})
    return rows


@pytest.mark.parametrize("algo", ["wail", "gail"])
def test_metrics_are_bit_identical_to_the_reference(algo, tmp_path):
    ref = json.loads(REFERENCE.read_text())[algo]
    now = run_metrics(algo, tmp_path)
    assert len(now) == len(ref)
    for i, (a, b) in enumerate(zip(now, ref, strict=True)):
        assert a == b, f"{algo}: line {i} differs: " + ", ".join(
            f"{k}: {a.get(k)!r} != {b.get(k)!r}" for k in sorted(set(a) | set(b))
            if a.get(k) != b.get(k))


def test_the_w1_diagnostic_changes_no_training_number(tmp_path):
    """``w1_every`` is monitoring: logging W1 every 2nd iteration leaves every other metric of
    the reference run as it was, and drops ``wail/w1_real`` from the odd iterations (0-based)."""
    ref = json.loads(REFERENCE.read_text())["wail"]
    now = run_metrics("wail", tmp_path, w1_every=2)
    for i, (a, b) in enumerate(zip(now, ref, strict=True)):
        if "iteration" in b and (b["iteration"] - 1) % 2 == 1:
            assert "wail/w1_real" not in a
            b = {k: v for k, v in b.items() if k != "wail/w1_real"}
        assert a == b, f"line {i}"


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        data = {algo: run_metrics(algo, Path(tmp) / algo) for algo in ("wail", "gail")}
    REFERENCE.parent.mkdir(exist_ok=True)
    REFERENCE.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {REFERENCE}", file=sys.stderr)


def test_the_matmul_cost_route_changes_rounding_only(tmp_path):
    """``cost_route="matmul"`` computes the same ground cost another way (to ~1e-12): the
    3-iteration WAIL run it gives is not bit-identical to the reference but agrees with it in
    every logged number to 1e-6 (relative), W1 and the dual objective included."""
    ref = json.loads(REFERENCE.read_text())["wail"]
    now = run_metrics("wail", tmp_path, cost_route="matmul")
    assert len(now) == len(ref)
    for i, (a, b) in enumerate(zip(now, ref, strict=True)):
        a, b = a.get("final", a), b.get("final", b)
        assert set(a) == set(b)
        for k in a:
            if isinstance(b[k], float):
                assert a[k] == pytest.approx(b[k], rel=1e-6, abs=1e-9), f"line {i}: {k}"
            else:
                assert a[k] == b[k], f"line {i}: {k}"
