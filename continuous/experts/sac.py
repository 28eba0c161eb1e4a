"""Train an expert with soft actor-critic (stable-baselines3) and export it like the TRPO experts.

``python -m continuous.expert --env ant --learner sac`` (the same as ``python -m
continuous.experts.sac --env ant``) trains SAC on the true reward, resuming from ``--run-dir``
(default ``scratch/experts/{env}_sac``) when a checkpoint is there, then exports into
``--out-dir`` (default ``{run_dir}/export``) the files of :mod:`continuous.experts.trpo`:

* ``expert_policy.pt``: ``{"kind": "sac", "state_dict", "env_id", "obs_dim", "hidden",
  "action_low", "action_high", "discrete", "learner"}``, the actor as a
  :class:`continuous.networks.SquashedGaussianPolicy`; load it with
  :func:`continuous.networks.load_expert_policy` (torch only, no stable-baselines3);
* ``demos.npz``: ``n_demos`` trajectories in the format of :mod:`continuous.demos.files`, with
  ``--demo-actions mean`` (default: the deterministic action, the squashed mean
  :math:`\\ell + \\frac12(\\tanh\\mu(s) + 1)(h - \\ell)`) or ``sampled`` (drawn from the squashed
  Gaussian); with ``--replace-shipped``, a file over 8 MB is written as ``demos.replay.npz``
  (reset seeds + actions, :mod:`continuous.demos.replay`; the full file goes to
  ``{run_dir}/demos_full.npz``);
* ``stats.json``: how it was made (learner ``SAC (stable-baselines3 X.Y.Z)``, the
  hyper-parameters, steps, gradient updates, resumes) and the expert's return over 50
  deterministic episodes beside a uniform-random policy's and the published references.

Launch, and resume after a kill or the end of a session (the same command: it continues from
``checkpoint.pt``; a larger ``--steps`` extends a finished run)::

    python -m continuous.expert --learner sac --env ant          # 1M steps -> scratch/experts/ant_sac
    python -m continuous.expert --learner sac --env humanoid     # 2M steps
    python -m continuous.expert --learner sac --env halfcheetah --steps 2000000
    python -m continuous.expert --learner sac --env ant --export-only --replace-shipped

Why an off-policy learner from a library: TRPO (:mod:`continuous.experts.trpo`) does not reach the
Ant / Humanoid / strong-HalfCheetah targets in this project's CPU budget; the expert is only a
demonstration source, so it is trained with a well-kept implementation (stable-baselines3's
SAC, the optional extra ``pip install ".[expert-sac]"``, imported only here and only when
training) rather than one of our own. Hyper-parameters: RL Zoo's ``hyperparams/sac.yml`` for
the MuJoCo tasks, see :data:`HYPERPARAMS_SOURCE`.

Checkpoints and resume. ``checkpoint.pt`` is written atomically (temporary file, then rename)
every ``--checkpoint-every`` environment steps and when the run is stopped: the SAC networks
(actor, twin critics, target critics), the Adam states of actor, critics and entropy
coefficient, :math:`\\log\\alpha`, the step and update counters, the episode statistics window
and the python / numpy / torch RNG states, a few MB: the small state a training that outlives a
session commits. The replay buffer (up to 1M transitions, gigabytes) is not in it. When training
stops (a signal, or the end of ``--steps``) the buffer is also written, atomically, to
``replay_buffer.pkl`` in the run directory (stable-baselines3's ``save_replay_buffer``; skip with
``--no-keep-replay-buffer``); a resume that finds it, written at the checkpoint's step, loads it
and goes on with the buffer it had, without a refill (a new episode starts, so the run is still
not bit-identical to an uninterrupted one). Otherwise (a fresh
machine, a ``kill -9`` after a later periodic checkpoint) the resumed run first refills the
buffer by running the current stochastic policy for ``--refill-steps`` steps (default
``learning_starts``) with no gradient update (uniform random actions if the checkpoint was
taken before the first update, as in the original warm-up), then continues the updates. A
refill is measured to cost the run its progress for a while: on Humanoid every refill tried
(10k to 400k steps, filled by the policy, the policy with noise, older actors or random actions)
was followed by a fall of the evaluation within 1,000 updates, later made up; a resume that
loaded the buffer did not fall (``studies.sac_refill_probe``; ``docs/results/experts.md``, "Why a
refilled resume collapses"). The refill steps are environment steps and count toward ``--steps``, and
``stats.json`` lists every resume (``resumes``: step, updates, how the buffer came back,
refill steps; ``refill_steps_total``). A resume refuses hyper-parameters that differ from the
checkpoint's, and drops the ``log.jsonl`` records and temporary files that a ``kill -9`` after
the last checkpoint left behind. SIGINT (Ctrl-C) and SIGTERM stop training at the next step boundary, write the
checkpoint, print the resume command and exit with 130 / 143 (= 128 + signal number).

Bad input (an unknown env or a discrete one, an option out of range, ``--run-dir`` at or under a
file or holding another env's or the TRPO learner's run, a resume with other hyper-parameters,
nothing to export, stable-baselines3 missing) ends with one ``error: ...`` line and exit 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import signal
import sys
import threading
import time
import warnings
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from continuous._io import (
    CLIParser,
    add_dataclass_arguments,
    atomic_torch_save,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_with,
    check_fields,
    check_seed,
    dataclass_from_args,
    prepare_dir,
    read_json,
    read_torch,
    remove_orphan_tmp,
    rng_state,
    set_rng_state,
)
from continuous.demos.files import save_export_demos
from continuous.envs import env_spec, fill_task_defaults, resolve_env_id, short_name
from continuous.experts.export import (
    choose_policy,
    export_candidates,
    export_in_fresh_interpreter,
    policy_references,
    read_checkpoints,
    reference_stats,
    require_run_dir,
    return_stats,
)
from continuous.networks import SquashedGaussianPolicy, load_expert_policy
from continuous.rl.rollout import evaluate

DATA_DIR = Path(__file__).resolve().parents[1] / "data"

#: The optional extra that installs stable-baselines3 (pyproject.toml).
EXTRA = "expert-sac"
#: Oldest stable-baselines3 this module is written for.
SB3_MIN = (2, 3)

#: Where the defaults of :class:`SACConfig` come from. RL Zoo's MuJoCo entries
#: (``HalfCheetah-v3: &mujoco-defaults`` and the tasks that inherit them) set only
#: ``n_timesteps: 1e6`` (Humanoid: ``2e6``), ``policy: MlpPolicy`` and ``learning_starts:
#: 10000``; everything else is stable-baselines3's SAC default (lr 3e-4, buffer 1M, batch 256,
#: tau 0.005, gamma 0.99, train_freq 1, gradient_steps 1, ent_coef "auto", net_arch 2x256 ReLU).
HYPERPARAMS_SOURCE = ("rl-baselines3-zoo hyperparams/sac.yml, '=== Mujoco Envs ===' "
                      "(github.com/DLR-RM/rl-baselines3-zoo), on stable-baselines3's SAC defaults")

#: Final returns of RL Zoo's SAC agents (benchmark.md of rl-baselines3-zoo: gym v3 tasks,
#: 1000-step episodes, one seed, the steps of sac.yml) and the best 10-seed average within 1M
#: steps of Tianshou's SAC (examples/mujoco/README.md of thu-ml/tianshou, v3 tasks).
PUBLISHED_SAC = {
    "HalfCheetah-v5": {"rl_zoo_sac": 9535.45, "rl_zoo_sac_steps": 1_000_000,
                       "tianshou_sac_1M": 12138.8},
    "Ant-v5": {"rl_zoo_sac": 4615.79, "rl_zoo_sac_steps": 1_000_000, "tianshou_sac_1M": 5850.2},
    "Humanoid-v5": {"rl_zoo_sac": 6232.29, "rl_zoo_sac_steps": 2_000_000,
                    "tianshou_sac_1M": 5488.5},
    "Hopper-v5": {"rl_zoo_sac": 2325.55, "rl_zoo_sac_steps": 1_000_000, "tianshou_sac_1M": 3542.2},
    "Walker2d-v5": {"rl_zoo_sac": 3863.20, "rl_zoo_sac_steps": 1_000_000,
                    "tianshou_sac_1M": 5007.0},
}

#: Fields of :class:`SACConfig` that a resume must not change (they define the learner).
FIXED_ON_RESUME = ("seed", "learning_rate", "buffer_size", "batch_size", "tau", "gamma",
                   "train_freq", "gradient_steps", "learning_starts", "ent_coef", "net_arch")

_CHECKPOINT_FORMAT = "continuous.expert_sac/1"


class MissingExtraError(ImportError):
    """stable-baselines3 (the ``expert-sac`` extra) is not installed or too old."""


def require_sb3():
    """Import stable-baselines3 or raise :class:`MissingExtraError` naming the extra."""
    try:
        import stable_baselines3  # lazy: the optional extra expert-sac, needed only to train
    except ImportError as e:
        raise MissingExtraError(
            f"--learner sac needs stable-baselines3 >= {SB3_MIN[0]}.{SB3_MIN[1]}, which is not "
            f"installed ({e}): pip install \"wail-ref[{EXTRA}]\" (in a checkout: pip install "
            f"-e \".[{EXTRA}]\")") from None
    version = tuple(int(x) for x in stable_baselines3.__version__.split(".")[:2])
    if version < SB3_MIN:
        raise MissingExtraError(
            f"--learner sac needs stable-baselines3 >= {SB3_MIN[0]}.{SB3_MIN[1]}, found "
            f"{stable_baselines3.__version__}: pip install -U \"wail-ref[{EXTRA}]\"")
    return stable_baselines3


@dataclass
class SACConfig:
    """Settings of SAC expert training (defaults: :data:`HYPERPARAMS_SOURCE`).

    ``steps`` is task-dependent: when not given it is ``TASK_DEFAULTS[env_id]["steps"]``, else
    ``BASE_DEFAULTS["steps"]``. :func:`check_sac_config` validates a config.
    """

    env: str = "ant"
    """Task with a Box action space: short name (ant, humanoid, halfcheetah, ...) or gymnasium
    id."""
    steps: int | None = None
    """Total environment steps (warm-up and resume refills included). Task-dependent."""
    seed: int = 0
    """Seed of stable-baselines3 (python, numpy, torch, the env, the action space)."""
    learning_rate: float = 3e-4
    """Adam learning rate of actor, critics and entropy coefficient (constant)."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity in transitions (not checkpointed; refilled on resume)."""
    batch_size: int = 256
    """Minibatch size of each gradient step."""
    tau: float = 0.005
    """Polyak coefficient of the target critics."""
    gamma: float = 0.99
    """Discount factor."""
    train_freq: int = 1
    """Environment steps between gradient phases."""
    gradient_steps: int = 1
    """Gradient steps per phase."""
    learning_starts: int = 10_000
    """Steps of uniform random actions before the first update."""
    refill_steps: int | None = None
    """Steps of the current policy, with no gradient update, that refill the replay buffer after
    a resume that cannot load ``replay_buffer.pkl`` (default: ``learning_starts``). A resume may
    change it."""
    keep_replay_buffer: bool = True
    """When training stops, also write the replay buffer to ``run_dir/replay_buffer.pkl`` (up to
    ``buffer_size`` x (2 obs_dim + act_dim + 3) x 4 bytes: never commit it), which a resume then
    loads instead of refilling."""
    ent_coef: str = "auto"
    """Entropy coefficient alpha: 'auto' (learned to the target entropy -dim(A)), 'auto_X'
    (learned, starting at X) or a fixed positive number."""
    net_arch: str = "256,256"
    """Hidden layer widths of actor and critics, comma-separated (ReLU)."""
    eval_every: int = 10_000
    """Evaluate the deterministic policy every this many steps (keeps the best in best.pt)."""
    eval_episodes: int = 10
    """Episodes per periodic evaluation."""
    checkpoint_every: int = 10_000
    """Write checkpoint.pt every this many steps (and when stopped)."""
    n_demos: int = 25
    """Demonstration trajectories to export."""
    demo_actions: str = "mean"
    """Actions of the exported demonstrations: mean (the deterministic squashed-mean action) or
    sampled (drawn from the squashed Gaussian)."""
    final_episodes: int = 50
    """Episodes of the final expert and random-policy evaluations."""
    run_dir: str = ""
    """Checkpoint directory (default: scratch/experts/{env}_sac under the working directory);
    training resumes from it."""
    out_dir: str = ""
    """Export directory (default: {run_dir}/export)."""
    replace_shipped: bool = False
    """Export into the package's shipped data continuous/data/{env}/, replacing the shipped
    expert (not with --out-dir)."""

    def __post_init__(self):
        fill_task_defaults(self, BASE_DEFAULTS, TASK_DEFAULTS)
        if self.refill_steps is None:
            self.refill_steps = self.learning_starts

    @property
    def hidden(self) -> tuple[int, ...]:
        """``net_arch`` as a tuple of ints."""
        return parse_net_arch(self.net_arch)


#: Value of the task-dependent ``SACConfig.steps`` for tasks not in ``TASK_DEFAULTS``.
BASE_DEFAULTS: dict = dict(steps=1_000_000)
#: RL Zoo's ``n_timesteps`` where it differs from 1M.
TASK_DEFAULTS: dict[str, dict] = {"Humanoid-v5": dict(steps=2_000_000)}


def parse_net_arch(text: str) -> tuple[int, ...]:
    """``"256,256"`` -> ``(256, 256)``; ``ValueError`` naming ``net_arch`` otherwise."""
    try:
        widths = tuple(int(w) for w in text.split(","))
    except ValueError:
        raise ValueError(f"net_arch must be comma-separated positive ints, got {text!r}") from None
    if not widths or min(widths) < 1:
        raise ValueError(f"net_arch must be comma-separated positive ints, got {text!r}")
    return widths


def _ent_coef(text: str) -> str | float:
    """The ``ent_coef`` argument of stable-baselines3's SAC (``ValueError`` if malformed)."""
    if text == "auto":
        return text
    try:
        x = float(text[5:] if text.startswith("auto_") else text)
    except ValueError:
        x = float("nan")
    if not (np.isfinite(x) and x > 0):
        raise ValueError(f"ent_coef must be 'auto', 'auto_X' or a number, X > 0, got {text!r}")
    return text if text.startswith("auto_") else x


def check_sac_config(cfg: SACConfig) -> None:
    """Raise ``ValueError`` naming the field of ``cfg`` that is wrong: a type, NaN / inf, the env
    (unknown, or without a Box action space), the seed, a count below 1 (``learning_starts``,
    ``refill_steps`` below 0), a rate or discount out of range, ``ent_coef``, ``net_arch``,
    ``demo_actions``, or ``replace_shipped`` together with ``out_dir``."""
    if not isinstance(cfg, SACConfig):
        raise TypeError(f"cfg must be a SACConfig, got {type(cfg).__name__}")
    check_fields(cfg)
    resolve_env_id(cfg.env)
    check_seed(cfg.seed)
    for name in ("steps", "buffer_size", "batch_size", "train_freq", "gradient_steps",
                 "eval_every", "eval_episodes", "checkpoint_every", "n_demos", "final_episodes"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(cfg, name)}")
    for name in ("learning_starts", "refill_steps"):
        if getattr(cfg, name) < 0:
            raise ValueError(f"{name} must be >= 0, got {getattr(cfg, name)}")
    if not cfg.learning_rate > 0:
        raise ValueError(f"learning_rate must be > 0, got {cfg.learning_rate}")
    if not (0 < cfg.tau <= 1 and 0 < cfg.gamma < 1):
        raise ValueError(f"need 0 < tau <= 1 and 0 < gamma < 1, got {cfg.tau}, {cfg.gamma}")
    _ent_coef(cfg.ent_coef)
    parse_net_arch(cfg.net_arch)
    if cfg.demo_actions not in ("mean", "sampled"):
        raise ValueError(f"demo_actions must be 'mean' or 'sampled', got {cfg.demo_actions!r}")
    if cfg.replace_shipped and cfg.out_dir:
        raise ValueError("replace_shipped writes into the shipped data directory: do not also "
                         f"give out_dir ({cfg.out_dir!r})")


def _spec(cfg: SACConfig):
    spec = env_spec(cfg.env)
    if spec.discrete:
        raise ValueError(f"env: SAC needs a Box action space, {spec.env_id} is Discrete (train "
                         "its expert with the default --learner trpo)")
    return spec


def _paths(cfg: SACConfig) -> tuple[Path, Path]:
    """(run directory, export directory) of ``cfg`` (defaults in :class:`SACConfig`)."""
    name = short_name(resolve_env_id(cfg.env))
    run_dir = Path(cfg.run_dir) if cfg.run_dir else Path("scratch") / "experts" / f"{name}_sac"
    if cfg.out_dir:
        out_dir = Path(cfg.out_dir)
    else:
        out_dir = DATA_DIR / name if cfg.replace_shipped else run_dir / "export"
    return run_dir, out_dir


def _load(path: Path, key: str = "policy") -> dict:
    """``torch.load`` of a file of a SAC run directory; ``ValueError`` naming it if empty,
    truncated or unreadable (:func:`continuous._io.read_torch`) or not a SAC run's file."""
    d = read_torch(path, "run_dir")
    if not isinstance(d, dict) or key not in d or d.get("learner") != "sac":
        raise ValueError(f"{path} is not a file of continuous.experts.sac")
    return d


def check_run_dir(run_dir: Path, spec) -> None:
    """Refuse a run directory that holds another env's run or a TRPO expert run."""
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        if (run_dir / "checkpoint.pt").is_file():
            _load(run_dir / "checkpoint.pt", "params")
        return
    stored = read_json(cfg_path, "run_dir")  # names the file: empty, torn, not JSON
    env_id, learner = stored.get("env_id"), stored.get("learner", "trpo")
    if learner != "sac":
        raise ValueError(f"run_dir: {run_dir} holds a {learner.upper()} expert run, not a SAC "
                         "one: pass another --run-dir")
    if env_id != spec.env_id:
        raise ValueError(f"run_dir: {run_dir} holds an expert run on {env_id}, not "
                         f"{spec.env_id}: pass another --run-dir")


def _check_resume(cfg: SACConfig, ck: dict, path: Path) -> None:
    """``ValueError`` listing the :data:`FIXED_ON_RESUME` fields that differ from ``ck``'s."""
    diff = [f"{k} {getattr(cfg, k)!r} (checkpoint: {ck['config'][k]!r})"
            for k in FIXED_ON_RESUME if ck["config"].get(k) != getattr(cfg, k)]
    if diff:
        raise ValueError(f"run_dir: {path} was trained with other hyper-parameters: "
                         + ", ".join(diff) + "; pass the checkpoint's values or another --run-dir")


def learner_name() -> str:
    """``"SAC (stable-baselines3 X.Y.Z)"`` of the installed stable-baselines3."""
    return f"SAC (stable-baselines3 {require_sb3().__version__})"


def hyperparameters(cfg: SACConfig) -> dict:
    """The stable-baselines3 ``SAC`` arguments that ``cfg`` sets (as recorded in stats.json)."""
    return {"policy": "MlpPolicy", "learning_rate": cfg.learning_rate,
            "buffer_size": cfg.buffer_size, "learning_starts": cfg.learning_starts,
            "batch_size": cfg.batch_size, "tau": cfg.tau, "gamma": cfg.gamma,
            "train_freq": cfg.train_freq, "gradient_steps": cfg.gradient_steps,
            "ent_coef": _ent_coef(cfg.ent_coef), "target_entropy": "auto (-dim(A))",
            "policy_kwargs": {"net_arch": list(cfg.hidden), "activation_fn": "ReLU"},
            "observations": "float32 (gymnasium.wrappers.DtypeObservation)",
            "source": HYPERPARAMS_SOURCE}


def make_model(cfg: SACConfig, spec):
    """A new stable-baselines3 ``SAC`` of ``cfg`` on one env of ``spec`` (CPU, seeded, silent).

    Observations are cast to float32 (``DtypeObservation``): the networks compute in float32
    anyway, and it halves the replay buffer (Humanoid: 348 floats per observation)."""
    sb3 = require_sb3()
    from stable_baselines3.common.logger import Logger  # lazy: the optional extra expert-sac

    with warnings.catch_warnings():  # "Box low's precision lowered": the bounds are +-inf
        warnings.simplefilter("ignore", UserWarning)
        env = gym.wrappers.DtypeObservation(gym.make(spec.env_id), np.float32)
    model = sb3.SAC(
        "MlpPolicy", env, learning_rate=cfg.learning_rate, buffer_size=cfg.buffer_size,
        learning_starts=cfg.learning_starts, batch_size=cfg.batch_size, tau=cfg.tau,
        gamma=cfg.gamma, train_freq=cfg.train_freq, gradient_steps=cfg.gradient_steps,
        ent_coef=_ent_coef(cfg.ent_coef), policy_kwargs={"net_arch": list(cfg.hidden)},
        seed=cfg.seed, device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))  # metrics go to log.jsonl
    return model


def actor_policy(model, spec) -> SquashedGaussianPolicy:
    """The model's actor as a :class:`SquashedGaussianPolicy` (a copy, torch only)."""
    return SquashedGaussianPolicy.from_sb3_actor(model.actor, spec.action_low, spec.action_high)


def model_state(model) -> dict:
    """What a checkpoint keeps of a stable-baselines3 SAC (no replay buffer)."""
    return {
        "params": model.get_parameters(),  # networks (actor, critics, targets) + optimizers
        "log_ent_coef": (model.log_ent_coef.detach().clone()
                         if model.ent_coef_optimizer is not None else None),
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "episode_num": int(model._episode_num),
        "ep_info_buffer": list(model.ep_info_buffer or []),
        "ep_success_buffer": list(model.ep_success_buffer or []),
        # stable-baselines3 draws replay minibatches from numpy's global RNG
        "rng": rng_state() | {"numpy": np.random.get_state()},  # noqa: NPY002
    }


def load_model_state(model, st: dict) -> None:
    """Restore :func:`model_state` into a ``model`` made by :func:`make_model` (same config)."""
    model.set_parameters(st["params"], exact_match=True, device="cpu")
    if st["log_ent_coef"] is not None:
        with torch.no_grad():
            model.log_ent_coef.copy_(st["log_ent_coef"])
    model.num_timesteps = st["num_timesteps"]
    model._n_updates = st["n_updates"]
    model._episode_num = st["episode_num"]
    # learn() creates these windows only when both are missing: restore both
    model.ep_info_buffer = deque(st["ep_info_buffer"], maxlen=model._stats_window_size)
    model.ep_success_buffer = deque(st["ep_success_buffer"], maxlen=model._stats_window_size)
    model._last_obs = None  # the env is new: the next learn() resets it
    set_rng_state(st["rng"])
    np.random.set_state(st["rng"]["numpy"])  # noqa: NPY002


class _StopFlag:
    """Context manager: SIGINT / SIGTERM only record the signal (``signum``); the training hook
    then stops stable-baselines3 at the next step boundary, so that the checkpoint is
    consistent. Main thread only; the previous handlers are restored on exit."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self) -> _StopFlag:
        self.signum, self.previous = None, {}
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self.previous[s] = signal.signal(s, self._record)
        return self

    def _record(self, signum, frame) -> None:
        self.signum = signum

    def __exit__(self, *exc) -> None:
        for s, h in self.previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


class _StepHook:
    """Called by stable-baselines3 after every environment step (as a function callback):
    periodic evaluation (log.jsonl, best.pt), periodic checkpoint, and ``False`` (stop) once a
    stop signal was recorded."""

    def __init__(self, run, stop: _StopFlag):
        self.run, self.stop = run, stop

    def __call__(self, _locals, _globals) -> bool:
        if self.stop.signum is not None:
            return False
        run = self.run
        n = run.model.num_timesteps
        if n % run.cfg.eval_every == 0 or n == run.cfg.steps:
            run.log_line(evaluate_now=True)
        if n % run.cfg.checkpoint_every == 0:
            run.save()
        return True


class SACRun:
    """One SAC expert run directory: the model, its bookkeeping, :meth:`save` and
    :meth:`train` (see the module docstring)."""

    def __init__(self, cfg: SACConfig, log=print, command: str | None = None):
        check_sac_config(cfg)
        require_sb3()
        torch.set_num_threads(1)
        self.cfg, self.log = cfg, log
        self.spec = _spec(cfg)
        self.run_dir, _ = _paths(cfg)
        prepare_dir(self.run_dir, "run_dir")
        check_run_dir(self.run_dir, self.spec)
        self.ckpt_path = self.run_dir / "checkpoint.pt"
        self.buffer_path = self.run_dir / "replay_buffer.pkl"
        self.model = make_model(cfg, self.spec)
        self.best_eval, self.resumes, self.wall_s = -np.inf, [], 0.0
        self.refill, self.phase, self.buffer_at = 0, "train", None
        if self.ckpt_path.exists():
            ck = _load(self.ckpt_path, "params")
            _check_resume(cfg, ck, self.ckpt_path)
            load_model_state(self.model, ck)
            remove_orphan_tmp(self.run_dir)  # left by a kill -9 during an atomic write
            truncate_log(self.run_dir / "log.jsonl", ck["num_timesteps"])
            self.best_eval, self.resumes, self.wall_s = ck["best_eval"], ck["resumes"], ck["wall_s"]
            if self.model.num_timesteps < cfg.steps:
                buffer = self._restore_buffer(ck)
                if buffer != "restored":
                    self.refill = min(cfg.refill_steps, cfg.steps - self.model.num_timesteps)
                # new episodes, not a replay of the first segment's
                self.model.env.seed(cfg.seed + 1000 * (len(self.resumes) + 1))
                self.resumes.append({"at_step": self.model.num_timesteps,
                                     "gradient_updates": self.model._n_updates,
                                     "replay_buffer": buffer,
                                     "refill_steps": self.refill,
                                     "refill_actions": None if buffer == "restored"
                                     else "policy" if self.model._n_updates
                                     else "uniform random",
                                     "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
                log(f"resumed from {self.ckpt_path} at step {self.model.num_timesteps} "
                    f"({self.model._n_updates} updates); replay buffer {buffer}; refilling it "
                    f"for {self.refill} steps")
        self.command = command or _command(cfg)
        atomic_write_json(dataclasses.asdict(cfg) | {"env_id": self.spec.env_id, "learner": "sac",
                                                     "command": self.command},
                          self.run_dir / "config.json")
        self._t0, self._s0 = time.time(), self.model.num_timesteps
        self._wall0 = self.wall_s

    def policy(self) -> SquashedGaussianPolicy:
        """The current actor as a :class:`SquashedGaussianPolicy`."""
        return actor_policy(self.model, self.spec)

    def _elapsed(self) -> float:
        return self._wall0 + time.time() - self._t0

    def _restore_buffer(self, ck: dict) -> str:
        """Load ``replay_buffer.pkl`` when the checkpoint says it was written at its own step and
        the buffer's fill (position, full, capacity) is the one the checkpoint recorded; returns
        how the buffer comes back: ``"restored"``, or why it is refilled instead."""
        from stable_baselines3.common.save_util import load_from_pkl  # lazy: extra expert-sac

        n = int(ck["num_timesteps"])
        if not self.buffer_path.is_file():
            return "refilled (no replay_buffer.pkl)"
        why = buffer_mismatch(ck)  # the step check first: no need to read a 1 GB file
        if why is None:
            try:
                rb = load_from_pkl(self.buffer_path)
            except Exception as e:  # a torn or foreign file: refill rather than fail the resume
                return f"refilled (replay_buffer.pkl unreadable: {type(e).__name__}: {e})"
            why = buffer_mismatch(ck, rb)
        if why is not None:
            return f"refilled ({why})"
        self.model.replay_buffer = rb
        self.buffer_at = n
        return "restored"

    def save(self, with_buffer: bool = False) -> None:
        """Write ``checkpoint.pt`` atomically; ``with_buffer`` (and ``keep_replay_buffer``):
        first ``replay_buffer.pkl``, and record its step in the checkpoint."""
        n, rb = int(self.model.num_timesteps), self.model.replay_buffer
        if with_buffer and self.cfg.keep_replay_buffer:
            atomic_write_with(self.buffer_path, self.model.save_replay_buffer)
            self.buffer_at = n
        atomic_torch_save(
            model_state(self.model) | {
                "format": _CHECKPOINT_FORMAT, "learner": "sac",
                "sb3_version": require_sb3().__version__, "env_id": self.spec.env_id,
                "config": dataclasses.asdict(self.cfg), "policy": self.policy().state_dict(),
                "hidden": list(self.cfg.hidden), "steps": int(self.model.num_timesteps),
                "best_eval": self.best_eval, "resumes": self.resumes, "wall_s": self._elapsed(),
                "replay_buffer_steps": self.buffer_at if self.buffer_at == n else None,
                "replay_buffer_fill": [rb.buffer_size, rb.pos, rb.full],
            },
            self.ckpt_path)

    def log_line(self, evaluate_now: bool) -> dict:
        """Append one record to ``log.jsonl`` (namespaced keys as in :mod:`continuous.experts.trpo`):
        training episode statistics, the last losses of stable-baselines3 and, with
        ``evaluate_now``, a deterministic evaluation (best.pt keeps the best)."""
        m, n = self.model, self.model.num_timesteps
        vals = m.logger.name_to_value
        eps = list(m.ep_info_buffer or [])
        rec = {
            "steps": n, "time": time.time(), "phase": self.phase,
            "steps_per_s": (n - self._s0) / max(time.time() - self._t0, 1e-9),
            "train/episode_return": float(np.mean([e["r"] for e in eps])) if eps else None,
            "train/episode_length": float(np.mean([e["l"] for e in eps])) if eps else None,
            "sac/gradient_updates": int(m._n_updates),
            "sac/actor_loss": vals.get("train/actor_loss"),
            "sac/critic_loss": vals.get("train/critic_loss"),
            "sac/ent_coef": vals.get("train/ent_coef"),
        }
        if evaluate_now:
            pol = self.policy()
            ev = evaluate(pol, self.spec, self.cfg.eval_episodes, seed=1_000_000 + n)
            rec["eval/return_mean"], rec["eval/return_std"] = ev.mean, ev.std
            rec["eval/length_mean"] = float(np.mean(ev.lengths))
            if ev.mean > self.best_eval and self.phase == "train":
                self.best_eval = ev.mean
                atomic_torch_save({"learner": "sac", "policy": pol.state_dict(),
                                   "hidden": list(self.cfg.hidden), "steps": n,
                                   "eval": ev.mean}, self.run_dir / "best.pt")
            self.log(f"steps {n} ({rec['steps_per_s']:.0f}/s, {self.phase}) train ret "
                     f"{rec['train/episode_return']} EVAL {ev.mean:.1f} +- {ev.std:.1f} "
                     f"(len {rec['eval/length_mean']:.0f}) alpha {rec['sac/ent_coef']}")
        with open(self.run_dir / "log.jsonl", "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        return rec

    def train(self) -> Path:
        """Refill (after a resume), then train to ``cfg.steps``; write checkpoint.pt and
        final.pt. A stop signal: checkpoint, resume command on stderr, ``SystemExit(128 +
        signal number)``."""
        m, cfg = self.model, self.cfg
        with _StopFlag() as stop:
            hook = _StepHook(self, stop)
            if self.refill:
                self.phase = "refill"
                saved = m.learning_starts, m.gradient_steps
                # no update during the refill; actions from the policy once it was updated
                m.gradient_steps = 0
                m.learning_starts = 0 if m._n_updates else m.num_timesteps + self.refill
                try:
                    m.learn(self.refill, callback=hook, reset_num_timesteps=False)
                finally:
                    m.learning_starts, m.gradient_steps = saved
            self.phase = "train"
            if stop.signum is None and m.num_timesteps < cfg.steps:
                m.learn(cfg.steps - m.num_timesteps, callback=hook, reset_num_timesteps=False)
            self.save(with_buffer=True)
            if stop.signum is not None:
                name = signal.Signals(stop.signum).name
                print(f"\n{name} during training: checkpoint saved at step {m.num_timesteps}; "
                      f"run directory {self.run_dir}; continue with\n  {self.command}",
                      file=sys.stderr)
                raise SystemExit(128 + stop.signum)
        atomic_torch_save({"learner": "sac", "policy": self.policy().state_dict(),
                           "hidden": list(cfg.hidden), "steps": int(m.num_timesteps)},
                          self.run_dir / "final.pt")
        return self.run_dir


def buffer_mismatch(ck: dict, rb=None) -> str | None:
    """Why the replay buffer ``rb`` (read from ``replay_buffer.pkl``) is not the one written
    with the checkpoint ``ck``, or ``None`` when it is: the checkpoint must say it was written at
    its own step (``replay_buffer_steps``; a periodic checkpoint or a kill writes none), and the
    buffer must be a stable-baselines3 ``ReplayBuffer`` with the fill (capacity, position, full)
    the checkpoint recorded. ``rb=None`` checks the step only."""
    from stable_baselines3.common.buffers import ReplayBuffer  # lazy: extra expert-sac

    n, fill = int(ck["num_timesteps"]), ck.get("replay_buffer_fill")
    if ck.get("replay_buffer_steps") != n:
        return (f"the checkpoint of step {n} was written after replay_buffer.pkl, by a periodic "
                "checkpoint or a kill")
    if rb is None:
        return None
    got = [type(rb).__name__, getattr(rb, "buffer_size", None), getattr(rb, "pos", None),
           getattr(rb, "full", None)]
    if not isinstance(rb, ReplayBuffer) or got[1:] != fill:
        return f"replay_buffer.pkl holds {got}, the checkpoint recorded ReplayBuffer {fill}"
    return None


def read_log(path: Path) -> list[dict]:
    """The records of a ``log.jsonl`` (``[]`` if there is none), skipping blank lines and a
    line that is not a JSON object (a torn last line after a kill)."""
    if not Path(path).is_file():
        return []
    out = []
    for ln in Path(path).read_text().split("\n"):
        try:
            rec = json.loads(ln) if ln.strip() else None
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict):
            out.append(rec)
    return out


def truncate_log(path: Path, steps: int) -> int:
    """Keep the records of ``log.jsonl`` up to ``steps`` (the checkpoint resumed from): drop
    those written after it and a torn last line (a kill during the write); returns how many
    lines were dropped."""
    if not path.exists():
        return 0
    lines = [ln for ln in path.read_text().split("\n") if ln.strip()]
    keep = []
    for ln in lines:
        try:
            rec = json.loads(ln)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and rec.get("steps", steps + 1) <= steps:
            keep.append(ln)
    if len(keep) != len(lines):
        atomic_write_bytes(path, "".join(ln + "\n" for ln in keep).encode())
    return len(lines) - len(keep)


def _command(cfg: SACConfig) -> str:
    """The CLI command of ``cfg``: ``env``, ``steps``, ``seed``, ``run_dir`` and every option that
    differs from its default."""
    defaults = SACConfig(env=cfg.env)
    parts = ["python", "-m", "continuous.expert", "--learner", "sac"]
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if f.name in ("env", "steps", "seed", "run_dir") or v != getattr(defaults, f.name):
            if f.name == "run_dir" and not v:
                v = str(_paths(cfg)[0])
            if isinstance(v, bool):
                parts.append(f"--{'' if v else 'no-'}{f.name.replace('_', '-')}")
            else:
                parts += [f"--{f.name.replace('_', '-')}", str(v)]
    return shlex.join(parts)


def train_sac_expert(cfg: SACConfig, log=print, command: str | None = None) -> Path:
    """Run (or resume) SAC on the true reward; returns the run directory."""
    return SACRun(cfg, log, command).train()


def export_sac_expert(cfg: SACConfig, log=print) -> dict:
    """Choose the better of ``best.pt`` / ``final.pt`` / ``checkpoint.pt`` over
    ``final_episodes`` deterministic episodes and write policy, demos and stats.json (needs
    torch only: the checkpoints hold the actor as a :class:`SquashedGaussianPolicy`)."""
    check_sac_config(cfg)
    torch.set_num_threads(1)
    spec = _spec(cfg)
    run_dir, out_dir = _paths(cfg)
    train_command = (f"python -m continuous.expert --learner sac --env {cfg.env} "
                     f"--run-dir {run_dir}")
    require_run_dir(run_dir, train_command)
    check_run_dir(run_dir, spec)
    files = read_checkpoints(run_dir, _load, train_command)
    ck = files.get("checkpoint.pt")
    candidates = export_candidates(files)
    chosen, ev, pol, d = choose_policy(
        candidates, lambda d: SquashedGaussianPolicy(spec.obs_dim, spec.act_dim, spec.action_low,
                                                     spec.action_high, tuple(d["hidden"])),
        spec, cfg.final_episodes, run_dir, log, lambda d: f"steps {d['steps']}")
    ev_sto, ev_rand, demos = policy_references(pol, spec, cfg.final_episodes, cfg.n_demos,
                                               cfg.demo_actions)
    meta = ck if ck is not None else {}
    sb3_version = meta.get("sb3_version") or require_sb3().__version__
    learner = f"SAC (stable-baselines3 {sb3_version})"
    prepare_dir(out_dir, "out_dir")
    atomic_torch_save({"kind": "sac", "state_dict": pol.state_dict(), "env_id": spec.env_id,
                       "obs_dim": spec.obs_dim, "hidden": list(pol.hidden),
                       "action_low": list(spec.action_low), "action_high": list(spec.action_high),
                       "discrete": False, "learner": learner},
                      out_dir / "expert_policy.pt")
    demo_file = save_export_demos(demos, out_dir, cfg.replace_shipped,
                                  keep_full=run_dir / "demos_full.npz")
    load_expert_policy(out_dir / "expert_policy.pt", spec)  # the file loads as it is read
    command = _command(cfg)
    if (run_dir / "config.json").exists():
        command = read_json(run_dir / "config.json", "run_dir").get("command", command)
    total = meta.get("steps", d["steps"])
    final = files.get("final.pt")
    resumes = meta.get("resumes", [])
    stats = {
        "env_id": spec.env_id,
        "scripted": False,
        "how": f"{learner} on the true reward (continuous.experts.sac), RL Zoo's MuJoCo "
               "hyper-parameters; the expert is only a demonstration source",
        "learner": learner,
        "hyperparameters": hyperparameters(cfg) if not meta else hyperparameters(
            SACConfig(**meta["config"])),
        "command": command,
        "config": dataclasses.asdict(cfg),
        "seed": cfg.seed,
        "checkpoint": chosen,
        "policy_steps": d["steps"],
        "training_steps_total": total,
        "gradient_updates": meta.get("n_updates"),
        "training_finished": final is not None and final["steps"] >= cfg.steps,
        "training_wall_s": meta.get("wall_s"),
        "resumes": resumes,
        "refill_steps_total": int(sum(r["refill_steps"] for r in resumes)),
        "resume_note": "the replay buffer is not in checkpoint.pt: a resume loaded it from "
                       "replay_buffer.pkl when the stop had written it at the checkpoint's step "
                       "(replay_buffer 'restored'), else refilled it by running the current "
                       "policy for refill_steps environment steps (counted in "
                       "training_steps_total) with no gradient update; a resumed run is not "
                       "bit-identical to an uninterrupted one",
        "expert_return": return_stats(ev),
        "expert_return_stochastic": {"mean": ev_sto.mean, "std": ev_sto.std,
                                     "mean_length": float(np.mean(ev_sto.lengths))},
        **reference_stats(ev_rand, demos, spec, cfg.demo_actions, demo_file),
        "published_sac": PUBLISHED_SAC.get(spec.env_id, {}),
    }
    atomic_write_json(stats, out_dir / "stats.json")
    log(f"exported {chosen} to {out_dir}: expert {ev.mean:.1f} +- {ev.std:.1f}, "
        f"random {ev_rand.mean:.1f}")
    return stats


def build_parser() -> argparse.ArgumentParser:
    """The CLI: one option per :class:`SACConfig` field and the mode flags."""
    p = CLIParser(prog="python -m continuous.expert --learner sac", description=__doc__,
                  formatter_class=argparse.RawDescriptionHelpFormatter)
    per = [f"{short_name(e)} {d['steps']}" for e, d in TASK_DEFAULTS.items()]
    add_dataclass_arguments(p, SACConfig,
                            default_help={"steps": f"{BASE_DEFAULTS['steps']}; {', '.join(per)}"})
    p.add_argument("--export-only", action="store_true",
                   help="skip training; export from the checkpoints in --run-dir (needs torch "
                        "only)")
    p.add_argument("--no-export", action="store_true", help="train only")
    return p


def build_config(argv=None) -> tuple[SACConfig, argparse.Namespace]:
    """Parse the command line into a checked config (``ValueError`` for bad values)."""
    args = build_parser().parse_args(argv)
    cfg = dataclass_from_args(SACConfig, args)
    check_sac_config(cfg)
    _spec(cfg)
    return cfg, args


def main(argv=None) -> None:
    """``python -m continuous.expert --learner sac``: bad input ends with one ``error:`` line
    and exit 2."""
    try:
        cfg, args = build_config(argv)
        if not args.export_only:
            run_dir = train_sac_expert(cfg)
            print(f"training done: {run_dir}")
            if args.no_export:
                return
        else:
            export_sac_expert(cfg)
            return
    except (ValueError, OSError, ImportError) as e:
        print("error: " + " ".join(str(e).split("\n")), file=sys.stderr)
        raise SystemExit(2) from None
    # a fresh interpreter, so that a long job exports with the current code
    export_in_fresh_interpreter("continuous.experts.sac", cfg)


if __name__ == "__main__":
    main()
