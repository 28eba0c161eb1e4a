"""Train an expert with TRPO+GAE on the true reward and write its demonstrations.

``python -m continuous.expert --env hopper`` trains (resuming from ``--run-dir``, default
``scratch/experts/{env}``, when a checkpoint is there), then exports into ``--out-dir``
(default ``{run_dir}/export``):

* ``expert_policy.pt``: ``{"state_dict", "env_id", "hidden", "discrete"}`` of the chosen
  policy (the observation-normalisation statistics are buffers inside the state_dict);
* ``demos.npz``: ``n_demos`` trajectories of the expert, in the format of
  :mod:`continuous.demos.files`, with ``--demo-actions mean`` (default: the deterministic expert's
  mean / arg-max action) or ``sampled`` (actions drawn from the expert's Gaussian /
  categorical policy, as the paper samples demonstrations from the expert policy); with
  ``--replace-shipped``, a file over 8 MB is written as ``demos.replay.npz`` (reset seeds +
  actions, :mod:`continuous.demos.replay`; the full file goes to ``{run_dir}/demos_full.npz``);
* ``stats.json``: how it was made (command, seed, steps, iterations, config, demo actions)
  and the expert's and a uniform-random policy's returns over 50 episodes beside the
  published references.

Train on an export with ``python -m continuous.train --env hopper --demo-file
scratch/experts/hopper/export/demos.npz``. Only ``--replace-shipped`` writes into the
package's shipped data ``continuous/data/{env}/`` (how the shipped experts were made).

``--export-only`` skips training and exports from the checkpoints in ``--run-dir`` (e.g. to
ship an interim expert while training goes on, labelled with the steps it has had). Bad input
(unknown env, an option out of range, ``--run-dir`` at or under a file or holding a run on
another env, nothing to export) ends with one ``error: ...`` line and exit code 2.

Expert training differs from the paper's TRPO table where our budget requires it (batch
8192 instead of 50000 steps, max KL 0.02, gamma 0.99 and 1000-step episodes of the v5 tasks);
rewards are scaled by a running standard deviation of the discounted return, which leaves the
optimal policy unchanged and makes the value regression well conditioned.
"""

from __future__ import annotations

import argparse
import sys

from continuous._io import CLIParser, add_dataclass_arguments, dataclass_from_args
from continuous.envs import short_name
from continuous.experts import sac as expert_sac
from continuous.experts.export import export_in_fresh_interpreter
from continuous.experts.scripted import export_scripted
from continuous.experts.trpo import (
    BASE_DEFAULTS,
    TASK_DEFAULTS,
    ExpertConfig,
    check_expert_config,
    export_expert,
    train_expert,
)

#: ``--learner`` values: TRPO (:mod:`continuous.experts.trpo`) and SAC
#: (:mod:`continuous.experts.sac`).
LEARNERS = ("trpo", "sac")


def build_parser() -> argparse.ArgumentParser:
    """The CLI: one option per :class:`ExpertConfig` field and the mode flags."""
    p = CLIParser(prog="python -m continuous.expert", description=__doc__,
                  formatter_class=argparse.RawDescriptionHelpFormatter)
    task_help = {}
    for k, v in BASE_DEFAULTS.items():
        per = [f"{short_name(e)} {d[k]}" for e, d in TASK_DEFAULTS.items() if k in d]
        task_help[k] = f"{v}" + (f"; {', '.join(per)}" if per else "")
    add_dataclass_arguments(p, ExpertConfig, default_help=task_help)
    p.add_argument("--export-only", action="store_true",
                   help="skip training; export from the checkpoints in --run-dir")
    p.add_argument("--no-export", action="store_true", help="train only")
    p.add_argument("--scripted", action="store_true",
                   help="export the task's scripted expert instead of training (MountainCar)")
    p.add_argument("--learner", choices=LEARNERS, default="trpo",
                   help="trpo (this module's options) or sac (continuous.experts.sac, "
                        "stable-baselines3's SAC, the optional extra expert-sac; `--learner sac "
                        "--help` lists its options) (default: trpo)")
    return p


def split_learner(argv: list[str]) -> tuple[str, list[str]]:
    """``(learner, the other arguments)`` of a command line (``--learner X`` or
    ``--learner=X``, default ``trpo``); ``ValueError`` for an unknown or missing value."""
    learner, rest, i = "trpo", [], 0
    while i < len(argv):
        a = argv[i]
        if a == "--learner" or a.startswith("--learner="):
            if "=" in a:
                learner = a.split("=", 1)[1]
            elif i + 1 < len(argv) and not argv[i + 1].startswith("--"):
                learner, i = argv[i + 1], i + 1
            else:
                raise ValueError("--learner needs a value: trpo or sac")
        else:
            rest.append(a)
        i += 1
    if learner not in LEARNERS:
        raise ValueError(f"unknown learner {learner!r}: use trpo (default) or sac")
    return learner, rest


def build_config(argv=None) -> tuple[ExpertConfig, argparse.Namespace]:
    """Parse the command line into a checked config; task defaults fill options not given
    (``ValueError`` for bad values)."""
    args = build_parser().parse_args(argv)
    if args.learner != "trpo":
        raise ValueError(f"build_config parses TRPO's options; --learner {args.learner}: use "
                         f"continuous.experts.{args.learner}.build_config")
    cfg = dataclass_from_args(ExpertConfig, args)
    check_expert_config(cfg)
    return cfg, args


def main(argv=None) -> None:
    """``python -m continuous.expert``: bad input ends with one ``error:`` line and exit 2;
    ``--learner sac`` hands the other arguments to :func:`continuous.experts.sac.main`."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        learner, rest = split_learner(argv)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    if learner == "sac":
        expert_sac.main(rest)
        return
    try:
        cfg, args = build_config(rest)
        if args.scripted:
            export_scripted(cfg)
            return
        if not args.export_only:
            run_dir = train_expert(cfg)
            print(f"training done: {run_dir}")
        if args.no_export:
            return
        if args.export_only:
            export_expert(cfg)
            return
    except (ValueError, OSError) as e:
        print("error: " + " ".join(str(e).split("\n")), file=sys.stderr)
        raise SystemExit(2) from None
    # a fresh interpreter, so that a long job exports with the current code
    export_in_fresh_interpreter("continuous.expert", cfg)


if __name__ == "__main__":
    main()
