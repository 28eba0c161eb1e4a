"""The files of a run directory of ``python -m continuous.train``: where its demonstrations and
its expert reference come from, reading and checking its checkpoint, its final policy, and
cutting its metrics back to the checkpoint on resume. (Its learned reward:
:meth:`continuous.rewards.LearnedReward.from_run`.)"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from continuous._io import atomic_write_bytes, package_relative, read_json, read_torch
from continuous.config import TrainConfig
from continuous.demos.files import shipped_demos_path
from continuous.envs import EnvSpec, resolve_env_id, short_name
from continuous.networks import hidden_of, make_policy


def demo_path(cfg: TrainConfig) -> Path:
    """The demonstration file of ``cfg``: ``demo_file``, or the shipped one for the task.

    Raises ``FileNotFoundError`` saying which: the given file does not exist, or the task has
    no shipped demonstrations (with the command that makes them).
    """
    if cfg.demo_file:
        p = Path(cfg.demo_file)
        if not p.exists():
            raise FileNotFoundError(f"demo_file: {p} does not exist")
        if not p.is_file():
            raise FileNotFoundError(f"demo_file: {p} is not a file")
        return p
    p = shipped_demos_path(cfg.env)
    if not p.exists():
        env_id = resolve_env_id(cfg.env)
        raise FileNotFoundError(
            f"no demonstrations shipped for {env_id} (looked for {p}): train and export an "
            f"expert first with `python -m continuous.expert --env {cfg.env}`, then pass "
            f"--demo-file scratch/experts/{short_name(env_id)}/export/demos.npz"
        )
    return p


def expert_reference(env: str) -> dict | None:
    """Expert and random returns from the shipped ``stats.json`` (``None`` if not shipped).

    ``stats_file`` is stored relative to the directory that holds the ``continuous`` package
    (the repository root, or site-packages when installed), e.g.
    ``continuous/data/hopper/stats.json``, so that result files do not carry the absolute
    paths of the machine they ran on.
    """
    p = shipped_demos_path(env).parent / "stats.json"
    if not p.exists():
        return None
    s = read_json(p, "stats", require=("expert_return", "random_return"))
    return {"expert": s["expert_return"]["mean"], "random": s["random_return"]["mean"],
            "expert_training_finished": s.get("training_finished"),
            "stats_file": package_relative(p)}


def normalized_score(ret: float, ref: dict | None) -> float | None:
    """(ret - random) / (expert - random) (paper Sec. 5: expert = 1, random = 0)."""
    if ref is None or ref["expert"] == ref["random"]:
        return None
    return (ret - ref["random"]) / (ref["expert"] - ref["random"])


def _truncate_metrics(path: Path, iteration: int) -> None:
    """Drop metric lines written after the checkpoint we resume from.

    A last line that is not a whole JSON object (a kill while it was written) is dropped with
    a note; a malformed line elsewhere raises ``ValueError`` naming the file and line.
    """
    if not path.exists():
        return
    lines = path.read_text().split("\n")
    numbered = [(i, ln) for i, ln in enumerate(lines, 1) if ln.strip()]
    keep = []
    for k, (i, ln) in enumerate(numbered):
        try:
            rec = json.loads(ln)
        except json.JSONDecodeError as e:
            rec, err = None, e.msg
        else:
            err = None if isinstance(rec, dict) and "iteration" in rec else "no 'iteration' key"
        if err is not None:
            if k == len(numbered) - 1:
                print(f"note: {path}, line {i}: dropped a torn last line ({len(ln)} characters, "
                      "written when the run was stopped)", file=sys.stderr)
                continue
            raise ValueError(f"{path}, line {i}: not a metrics record ({err}); delete or fix "
                             "that line, then resume again")
        if rec["iteration"] <= iteration:
            keep.append(ln)
    atomic_write_bytes(path, "".join(ln + "\n" for ln in keep).encode())


#: Keys every checkpoint of :meth:`Trainer.state_dict` has (``demo_sha256`` is newer).
_CHECKPOINT_KEYS = ("policy", "value", "value_optimizer", "reward_net", "reward_optimizer",
                    "bc_optimizer", "sampler", "obs_rms", "ret_rms", "ret_acc", "iteration",
                    "bc_epochs_done", "recent_returns", "wall_time", "rng", "config")


def load_checkpoint(run_dir: str | Path) -> dict:
    """Read and check ``run_dir/checkpoint.pt``.

    Raises ``FileNotFoundError`` (no such directory or checkpoint) or ``ValueError`` (empty,
    truncated or unreadable file; not a :meth:`Trainer.state_dict`), naming the file.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"resume: {run_dir} is not a directory"
                                if run_dir.exists() else f"resume: {run_dir} does not exist")
    ck = run_dir / "checkpoint.pt"
    if not ck.is_file():
        raise FileNotFoundError(f"resume: no checkpoint.pt in {run_dir} (not a run directory of "
                                "continuous.train, or stopped before its first checkpoint)")
    try:  # empty, truncated, random bytes, a pickle of something else
        st = read_torch(ck, "resume")
    except ValueError as e:
        raise ValueError(f"{e}; the run cannot be resumed from it") from None
    if not isinstance(st, dict):
        raise ValueError(f"resume: {ck} holds a {type(st).__name__}, not a continuous.train "
                         "checkpoint")
    missing = [k for k in _CHECKPOINT_KEYS if k not in st]
    if missing:
        hint = (" (it is an expert-training checkpoint of continuous.expert)"
                if "best_eval" in st else "")
        raise ValueError(f"resume: {ck} is not a continuous.train checkpoint{hint}: missing "
                         f"keys {missing}")
    if not isinstance(st["config"], dict):
        raise ValueError(f"resume: {ck}: 'config' is a {type(st['config']).__name__}, not a dict")
    return st


def load_final_policy(run_dir: str | Path, spec: EnvSpec, what: str = "RUN_DIR"):
    """The final policy of a finished run (``run_dir/final_model.pt``'s ``policy``, the
    observation statistics inside) as a :func:`continuous.networks.make_policy` network of
    ``spec``. ``ValueError`` / ``FileNotFoundError`` name the file, prefixed with ``what``
    (:func:`continuous._io.read_torch`)."""
    state = read_torch(Path(run_dir) / "final_model.pt", what, require=("policy",))["policy"]
    net = "logits_net." if spec.discrete else "mean_net."
    policy = make_policy(spec, hidden_of(state, net))
    policy.load_state_dict(state)
    return policy
