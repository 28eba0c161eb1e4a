"""Train WAIL, GAIL or BC from shipped demonstrations: ``python -m continuous.train``.

Example::

    python -m continuous.train --env hopper --algo wail --demos 1 --steps 1000000 --seed 0

One iteration of WAIL (Algorithm 1) / GAIL:

1. sample ``n_envs * steps_per_env`` steps with the policy (true rewards are recorded for
   monitoring only and never used for learning);
2. ``reward_steps`` Adam steps on the reward: WAIL ascends the regularised OT dual
   (Eq. (reg_ot), :func:`continuous.rewards.wail_dual_objective`) on minibatches of
   (policy, expert) state-action pairs; GAIL descends the discriminator's logistic loss;
3. one TRPO step (with GAE and value regression) on the reward
   :math:`\\hat r(s,a) - \\lambda \\log\\pi_{\\theta_\\text{old}}(a\\mid s)` (Eq. (policy_gradient)),
   with absorbing states for terminated episodes (see :mod:`continuous.rewards`).

BC maximises the expert actions' likelihood with Adam and uses no environment steps except
for evaluation.

Task-dependent options (``--steps``, ``--n-envs``, ``--steps-per-env``, ``--max-kl``, ``--lam``,
``--log-std-init``, ``--epsilon``, ``--bc-epochs``, ``--bc-init-epochs``) default to the task's values in
``TASK_DEFAULTS`` (else ``BASE_DEFAULTS``); ``train(TrainConfig(...))`` resolves them the same
way (:class:`TrainConfig`) and ``config.json`` holds the values used. ``--steps`` is rounded
up to whole iterations of ``n_envs * steps_per_env`` steps (the run says so).

Run directory ``{out}/{env}__{algo}__d{demos}__s{seed}__{time}/`` (printed at the start and in
the final line): ``config.json``, ``metrics.jsonl`` (one JSON object per iteration; keys
namespaced ``train/``, ``eval/``, ``trpo/``, ``value/``, ``wail/``, ``gail/``, ``bc/``,
``time/``; documented in docs), ``checkpoint.pt`` (atomic, every ``checkpoint_every``
iterations and when stopped), ``results.json`` (final evaluation: ``eval_episodes``
deterministic episodes, mean, std and normalized score (expert = 1, random = 0) against the
shipped expert's ``stats.json``).

Stopping: Ctrl-C (SIGINT) or SIGTERM, during training or the final evaluation, saves the last
completed iteration's checkpoint, prints the resume command and exits with 130 (SIGINT) or 143
(SIGTERM) = 128 + the signal number. The handlers are installed explicitly, so a run started
in the background by a script (which starts with SIGINT ignored) stops the same way.
``--resume RUN_DIR`` continues exactly where the checkpoint stopped (RNG and simulator states
are saved): it refuses a demonstration file whose SHA-256 differs from the one the run started
with, warns about options that contradict the checkpoint (only ``--steps``, ``--bc-epochs``
and ``--progress`` are taken from the command line), drops a torn last line of
``metrics.jsonl`` and removes temporary files that a kill during a write left behind.

Bad input (an option out of range, NaN / inf, a seed outside ``0 .. 2**32 - 1``, ``--out`` at
or under a file, a missing or unreadable demo file or checkpoint, a reward minibatch whose
cost matrix cannot fit in memory) ends with one ``error: ...`` line and exit code 2, before a
run directory is created.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import time
from pathlib import Path

from continuous._io import (
    CLIParser,
    add_dataclass_arguments,
    atomic_write_json,
    dataclass_from_args,
    file_sha256,
    package_relative,
    prepare_dir,
    remove_orphan_tmp,
)

# the run configuration lives in continuous.config (no torch), the loop in continuous.trainer;
# both are re-exported here, where users and earlier versions import them from
from continuous.config import (  # noqa: F401
    ABSORBING_INPUTS,
    ALGOS,
    BASE_DEFAULTS,
    BC_PROTOCOLS,
    EARLIER_POLICY_STEPS,
    MAX_STEPS,
    OBS_NORM_WARMUP_RULE,
    RESUME_OPTIONS,
    REWARD_STEP_BYTES_PER_PAIR,
    TASK_DEFAULTS,
    VALUES_BEFORE_FIELD,
    TrainConfig,
    check_config,
    stored_config,
    stored_config_fields,
)
from continuous.demos.dataset import check_demo_subsample
from continuous.demos.files import demo_fingerprints, load_demos
from continuous.envs import resolve_env_id, short_name
from continuous.rewards import LearnedReward
from continuous.runs import (  # noqa: F401
    _truncate_metrics,
    demo_path,
    expert_reference,
    load_checkpoint,
    normalized_score,
)
from continuous.trainer import (  # noqa: F401
    TRAINERS,
    BCTrainer,
    FrozenRewardTrainer,
    GAILTrainer,
    Trainer,
    TrainerCallback,
    WAILTrainer,
)


def make_run_dir(cfg: TrainConfig) -> Path:
    """Create and return ``{out}/{env}__{algo}__d{demos}__s{seed}__{time}`` (``_1``, ``_2``, ...
    appended when taken). Race-free: each name is claimed by ``mkdir`` (which fails if it
    exists), so runs started at the same time never share or fail on a directory. Raises
    ``ValueError`` if ``out`` is a file, lies under one, or cannot be created."""
    out = prepare_dir(cfg.out, "out")
    name = short_name(resolve_env_id(cfg.env))
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = f"{name}__{cfg.algo}__d{cfg.demos}__s{cfg.seed}__{stamp}"
    for k in range(100_000):
        d = out / (base if k == 0 else f"{base}_{k}")
        try:
            d.mkdir()
        except FileExistsError:
            continue
        return d
    raise RuntimeError(f"out: no free run directory name {base}_k in {out}")


def train(cfg: TrainConfig, run_dir: Path | None = None) -> dict:
    """Validate, create a run directory (unless given), train, evaluate.

    ``cfg`` is checked (:func:`check_config`) before anything is written; ``config.json``
    holds it with the task-dependent values resolved. Returns the contents of
    ``results.json`` plus ``"run_dir"``.
    """
    cfg = check_config(cfg)
    # bad demos, or a demo_subsample period longer than them, fail before a run dir exists,
    # as a reward_from run whose files are missing or torn
    demos = load_demos(demo_path(cfg), cfg.env, cfg.demos)
    check_demo_subsample(demos, cfg.demo_subsample)
    if cfg.algo == "rl" and cfg.reward_from not in ("survival", "env"):
        LearnedReward.from_run(cfg.reward_from)
    created = run_dir is None
    run_dir = make_run_dir(cfg) if created else prepare_dir(run_dir, "run_dir")
    print(f"run directory: {run_dir}", file=sys.stderr)
    try:
        trainer = Trainer(cfg, run_dir)
    except BaseException:
        if created and not any(run_dir.iterdir()):
            run_dir.rmdir()  # leave no empty run directory behind a bad configuration
        raise
    atomic_write_json({"config": dataclasses.asdict(trainer.cfg), "env_id": trainer.spec.env_id,
                       "command": "python -m continuous.train " + shlex.join(sys.argv[1:]),
                       "absorbing_cost": trainer.absorbing_cost,
                       "demo_file": None if trainer.demo_file is None
                       else package_relative(trainer.demo_file),
                       "demo_sha256": trainer.demo_sha256},
                      run_dir / "config.json", allow_nan=False)
    return {**trainer.run(), "run_dir": str(run_dir)}


def resume(run_dir: str | Path, **overrides) -> dict:
    """Continue the run in ``run_dir`` from its checkpoint (``overrides``: e.g. ``steps``).

    Refuses (``ValueError``) a demonstration file whose SHA-256 differs from the one stored in
    the checkpoint, removes temporary files left by a kill during a write, and drops a torn
    last line of ``metrics.jsonl``. Returns the contents of ``results.json`` plus
    ``"run_dir"``.
    """
    return _resume(Path(run_dir), load_checkpoint(run_dir), overrides)


def _resume(run_dir: Path, st: dict, overrides: dict) -> dict:
    ck = run_dir / "checkpoint.pt"
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    bad = sorted(set(overrides) - known)
    if bad:
        raise ValueError(f"resume: unknown TrainConfig fields {bad}")
    unknown = sorted(set(st["config"]) - known)
    if unknown:
        print(f"warning: {ck}: ignoring settings this version does not have: {unknown}",
              file=sys.stderr)
    cfg = TrainConfig(**(stored_config_fields(st["config"], drop_unknown=True) | overrides))
    cfg = check_config(cfg)
    demo_file = demo_path(cfg)
    saved = st.get("demo_sha256")
    if saved is None:
        print(f"warning: {ck} stores no demonstration fingerprint (an older run): {demo_file} "
              "is used unchecked", file=sys.stderr)
    else:
        if saved not in demo_fingerprints(demo_file):
            now = file_sha256(demo_file)
            raise ValueError(
                f"resume: the demonstration file {demo_file} changed since the run started "
                f"(SHA-256 now {now[:16]}..., checkpoint {saved[:16]}...): restore the file the "
                "run was trained on, or start a new run")
    for p in remove_orphan_tmp(run_dir):
        print(f"note: removed {p.name}, a temporary file left by an interrupted write",
              file=sys.stderr)
    trainer = Trainer(cfg, run_dir)
    try:
        trainer.load_state_dict(st)
    except (KeyError, RuntimeError, ValueError, TypeError, AttributeError) as e:
        if trainer.sampler is not None:
            trainer.sampler.close()
        first = (str(e).strip().splitlines() or [""])[0]
        raise ValueError(f"resume: {ck} does not fit this run's networks and settings "
                         f"({type(e).__name__}: {first})") from None
    print(f"resuming from iteration {trainer.iteration} ({trainer.steps_done} steps) in "
          f"{run_dir}", file=sys.stderr)
    return {**trainer.run(), "run_dir": str(run_dir)}


def _task_default_help() -> dict[str, str]:
    """``--help`` text of the task-dependent defaults: the base value and each task's."""
    out = {}
    for k, v in BASE_DEFAULTS.items():
        per = [f"{short_name(env_id)} {d[k]}" for env_id, d in TASK_DEFAULTS.items() if k in d]
        out[k] = f"{v}" + (f"; {', '.join(per)}" if per else "")
    # resolved from other fields, not per task (TrainConfig.__post_init__)
    out["obs_norm_warmup"] = OBS_NORM_WARMUP_RULE
    return out


def build_parser() -> argparse.ArgumentParser:
    """The CLI: one option per :class:`TrainConfig` field, plus ``--resume RUN_DIR``."""
    p = CLIParser(prog="python -m continuous.train", description=__doc__,
                  formatter_class=argparse.RawDescriptionHelpFormatter)
    add_dataclass_arguments(p, TrainConfig, default_help=_task_default_help())
    steps = next(a for a in p._actions if a.dest == "steps")
    steps.help = steps.help.replace(
        " (default:", f" At most {MAX_STEPS} (10**10). 0 trains nothing: the run evaluates the "
        "initial policy (after the BC initialisation, if bc_init_epochs > 0) (default:", 1)
    p.add_argument("--resume", metavar="RUN_DIR", default=None,
                   help="continue the run in RUN_DIR from its checkpoint (options other than "
                        "--steps, --bc-epochs and --progress are taken from the checkpoint; a "
                        "contradicting one is named in a warning)")
    return p


def _resume_from_args(args: argparse.Namespace) -> dict:
    run_dir = Path(args.resume)
    st = load_checkpoint(run_dir)
    saved = st["config"]
    conflicts = []
    for f in dataclasses.fields(TrainConfig):
        v = getattr(args, f.name)
        if v is None or f.name in RESUME_OPTIONS:
            continue
        same = (resolve_env_id(v) == resolve_env_id(saved.get("env", v))
                if f.name == "env" else saved.get(f.name) == v)
        if not same:
            conflicts.append(f"--{f.name.replace('_', '-')} {v} (the run has "
                             f"{saved.get(f.name)!r})")
    if conflicts:
        print(f"warning: --resume continues with the checkpoint's settings; ignoring "
              f"{', '.join(conflicts)}; only --steps, --bc-epochs and --progress apply",
              file=sys.stderr)
    over = {k: getattr(args, k) for k in RESUME_OPTIONS if getattr(args, k) is not None}
    return _resume(run_dir, st, over)


def main(argv=None) -> None:
    """``python -m continuous.train``: bad input ends with one ``error:`` line and exit 2."""
    p = build_parser()
    args = p.parse_args(argv)
    try:
        if args.resume:
            res = _resume_from_args(args)
        else:
            res = train(dataclass_from_args(TrainConfig, args))
    except (ValueError, OSError) as e:
        p.exit(2, "error: " + " ".join(str(e).split("\n")) + "\n")
    ns = res["normalized_score"]
    print(f"{res['env_id']} {res['algo']} d{res['demos']} s{res['seed']}: "
          f"return {res['eval_return_mean']:.1f} +- {res['eval_return_std']:.1f} over "
          f"{res['eval_episodes']} episodes"
          + (f", normalized {ns:.3f}" if ns is not None else " (no expert reference)")
          + f"; run directory {res['run_dir']}")


if __name__ == "__main__":
    main()
