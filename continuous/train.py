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
import copy
import dataclasses
import functools
import json
import shlex
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from continuous._io import (
    CLIParser,
    add_dataclass_arguments,
    atomic_torch_save,
    atomic_write_bytes,
    atomic_write_json,
    check_fields,
    check_seed,
    dataclass_from_args,
    file_sha256,
    fill_task_defaults,
    prepare_dir,
    read_json,
    read_torch,
    remove_orphan_tmp,
    rng_state,
    seed_everything,
    set_rng_state,
)
from continuous.bc import fit_bc, fit_bc_validated
from continuous.demos import (
    check_demo_subsample,
    demo_fingerprints,
    load_demos,
    shipped_demos_path,
    subsample_demos,
)
from continuous.envs import (
    RunningMeanStd,
    discounted_return_std,
    env_spec,
    resolve_env_id,
    short_name,
)
from continuous.networks import ScalarNet, ValueNet, input_layer, make_policy
from continuous.obs_groups import parse_obs_groups
from continuous.rewards import (
    FeatureScaler,
    FrozenReward,
    cost_feature_columns,
    cost_feature_groups,
    cost_shares,
    demo_samples,
    expert_diameter,
    gail_discriminator_loss,
    ground_cost,
    policy_rewards,
    random_reference_features,
    reward_inputs,
    rollout_samples,
    wail_dual_objective,
)
from continuous.rollout import Sampler, evaluate
from continuous.trpo import update_policy
from wail_ref._validation import check_memory

ALGOS = ("wail", "gail", "bc", "rl")
#: TrainConfig.bc_protocol values (continuous.bc: fit_bc, fit_bc_validated)
BC_PROTOCOLS = ("epochs", "gail")
#: Values of ``TrainConfig.absorbing_input`` (continuous.rewards.reward_inputs).
ABSORBING_INPUTS = ("flag", "cost")


@dataclass
class TrainConfig:
    """Settings of an imitation run.

    Fields whose default is ``None`` are task-dependent: on construction each one not given
    is set to the task's value, ``TASK_DEFAULTS[env_id][name]``, else ``BASE_DEFAULTS[name]``.
    The CLI builds its config the same way, so ``train(TrainConfig(env="mountaincar"))`` is
    the same run as ``python -m continuous.train --env mountaincar``. (``dataclasses.replace``
    copies the resolved values: replacing ``env`` keeps the old task's.) :func:`check_config`
    validates a config.
    """

    env: str = "hopper"
    """Task: short name (hopper, walker, halfcheetah, reacher, cartpole, acrobot, mountaincar,
    ...) or a gymnasium id."""
    algo: str = "wail"
    """wail | gail | bc | rl (TRPO on a frozen learned reward, see reward_from)."""
    demos: int = 1
    """Number of expert trajectories used (the first N of the demo file)."""
    steps: int | None = None
    """Environment steps of training (WAIL/GAIL), rounded up to whole iterations of n_envs *
    steps_per_env (MuJoCo's default 1M runs 489 iterations of 2048: 1,001,472 steps; a chosen
    budget that is rounded says so once); BC uses bc_epochs instead. Task-dependent."""
    seed: int = 0
    """Seed of environments, networks and minibatches."""
    out: str = "runs"
    """Parent directory of the run directory."""
    demo_file: str = ""
    """Demonstration .npz (default: the file shipped in continuous/data/{env}/)."""
    n_envs: int | None = None
    """Parallel environments (SyncVectorEnv). Task-dependent."""
    steps_per_env: int | None = None
    """Steps per environment per iteration (batch = n_envs * steps_per_env; the paper's
    50000 is too large for a 1M-step budget; MuJoCo 16 x 128 = 2048, sb3-contrib / RL Zoo's
    batch: 2.5 times the updates of the earlier 16 x 320; with lambda 0.95, max KL 0.01 and
    log-std 0 Hopper's true reward reaches sb3-contrib's TRPO score or more, Walker2d and
    HalfCheetah somewhat below it so far, docs/results/policy_step.md). Task-dependent."""
    gamma: float | None = None
    """Discount factor (paper's TRPO table: 0.995 for MuJoCo with 2000-step episodes)."""
    lam: float | None = None
    """GAE lambda (paper's tau; MuJoCo 0.95 as the RL Zoo's TRPO, classic control 0.97).
    Task-dependent."""
    max_kl: float | None = None
    """TRPO trust region radius (paper and sb3-contrib: 0.01; with the earlier 5120-step
    batches 0.02 learned faster, with 2048-step batches 0.01 matches sb3-contrib).
    Task-dependent."""
    damping: float = 0.1
    """Fisher damping in conjugate gradient (paper lists 0.01; 0.1 is steadier on small
    batches)."""
    cg_iters: int = 10
    """Conjugate-gradient iterations of the TRPO step's natural-gradient solve."""
    fvp_stride: int = 5
    """Fisher-vector products in conjugate gradient use every k-th sample (as OpenAI
    baselines' TRPO); the KL bound is still checked on the whole batch."""
    vf_lr: float = 1e-3
    """Adam learning rate of the value network."""
    vf_epochs: int = 10
    """Value regression passes per iteration."""
    vf_minibatch: int = 256
    """Value regression minibatch size."""
    log_std_init: float | None = None
    """Initial log std of the Gaussian policy (MuJoCo 0, as sb3's; classic control -0.5).
    Task-dependent."""
    entropy_weight: float | None = None
    """lambda of Eq. (policy_gradient): the reward is r - lambda log pi_old(a|s). Per step, so it
    is the MaxEnt temperature; wail_ref's entropy_weight lambda corresponds to
    lambda / (1 - gamma) here (wail_ref.temperature_for; continuous.learners converts)."""
    scale_rewards: bool = True
    """Divide learned rewards by the running std of the discounted return (positive scaling:
    the optimal policy is unchanged)."""
    epsilon: float | None = None
    """OT regularisation epsilon (paper's WAIL table: 0.01 for Hopper/Walker/CartPole).
    Task-dependent."""
    regularization: str = "l2"
    """Omega: l2 (paper) or entropic."""
    reward_lr: float | None = None
    """Adam learning rate of the reward / discriminator (paper: 0.01, too large for Adam on
    our batch sizes; CartPole 1e-4: at 3e-4 the potential re-fits minibatch noise once the
    measures match and 2 of 5 seeds lost a converged policy, benchmarks.late_collapse)."""
    reward_steps: int | None = None
    """Reward (or discriminator) Adam steps per iteration (K; 5, finite-garnet 50: with 5 the
    potential lags the policy and the finite-MDP loop oscillates 0.2-0.65 away from the exact
    optimum, with 50 it settles near it, benchmarks/results/bench_finite_mdp.json)."""
    reward_minibatch: int | None = None
    """Policy and expert samples per reward minibatch (the cost matrix is this squared)."""
    standardize: bool | None = None
    """Standardise [s, a] before the ground cost and the reward net: centre on the expert's
    mean, divide by max(expert std, random-action std) per feature (continuous.rewards.
    FeatureScaler)."""
    reference_steps: int = 2000
    """Uniform-random-action steps whose per-feature std floors the expert's in the feature
    scaling (0 = expert std only); preprocessing, not counted in ``steps``."""
    absorbing: bool = True
    """Absorbing states for terminated episodes (DAC), so the reward's constant cannot pay the
    agent to survive or to fall; see continuous.rewards."""
    absorbing_cost: float = -1.0
    """Ground cost between a real and the absorbing state-action (<0: absorbing_cost_scale
    times the expert features' diameter)."""
    absorbing_cost_scale: float = 1.0
    """Multiple of the expert diameter used as absorbing cost when absorbing_cost < 0."""
    absorbing_input: str = "flag"
    """The absorbing state's input to the reward net: 'flag' (the indicator 1, DAC's; the
    absorbing input is then at distance 1 from the expert's centroid) or 'cost' (the indicator
    times the absorbing cost c, the ground cost's distance); see continuous.rewards.
    reward_inputs and docs/results.md (the Humanoid survival trap)."""
    cost_obs_groups: str = ""
    """Observation coordinates the WAIL ground cost and the reward net / GAIL discriminator
    see: "" = the whole observation; otherwise a comma-separated list of group names to keep
    (the task's groups: continuous.obs_groups.OBS_GROUPS, e.g. Ant-v5 qpos, qvel, cfrc_ext).
    The actions are always included; the policy and value net keep the whole observation; the
    demonstrations stay as shipped. WAIL / GAIL only (a frozen reward, algo rl, keeps the
    selection of its run)."""
    log_cost_shares: bool = False
    """Monitoring, not a setting: each WAIL / GAIL iteration logs cost_share/{group} and
    cost_share/actions, each feature group's share of the squared scaled ground-cost distance
    over the pairs of real policy and real expert samples of the last reward minibatch
    (continuous.rewards.cost_shares; they sum to 1, null when a side has no real sample).
    Changes no training number."""
    bc_epochs: int | None = None
    """BC: passes over the demonstrations (2000, as the imitation library's Hopper BC).
    Task-dependent."""
    bc_lr: float = 1e-3
    """BC: Adam learning rate."""
    bc_minibatch: int = 256
    """BC: minibatch size."""
    bc_protocol: str = "epochs"
    """BC: 'epochs' (bc_epochs shuffled passes over every kept pair, the last parameters) or
    'gail' (GAIL's experiments: 70/30 train / held-out split, 20,000 Adam steps on minibatches
    of 128 drawn with replacement, the snapshot with the smallest held-out squared error of the
    mean action, scored every 1000 steps; continuous.bc.fit_bc_validated, split and minibatches
    from seed; bc_epochs and bc_minibatch unused). algo bc only: BC initialisation of WAIL/GAIL
    always runs bc_init_epochs epochs."""
    bc_init_epochs: int | None = None
    """WAIL/GAIL: BC pre-training epochs of the initial policy weights theta^(0), an input of
    Algorithm 1 (0 = random initialisation as in the paper's experiments). On Hopper with one
    demonstration it more than doubles the return reached after 300k steps. Task-dependent."""
    eval_episodes: int = 50
    """Episodes of the final evaluation (deterministic policy)."""
    w1_every: int = 10
    """Iterations between the exact-W1 diagnostic ``wail/w1_real`` (POT's network simplex on the
    real samples of the last reward minibatch, about 50 ms on 512 x 512 pairs: every iteration
    it was about 40 % of WAIL's reward step, benchmarks/results/bench_continuous.json); 0 =
    never. Monitoring only: no training number depends on it."""
    monitor_episodes: int = 0
    """If > 0, also evaluate this many deterministic episodes every monitor_every iterations."""
    monitor_every: int = 10
    """Iterations between monitoring evaluations."""
    checkpoint_every: int = 5
    """Iterations between checkpoints."""
    progress: bool = True
    """Show a tqdm progress bar."""
    reward_from: str = ""
    """algo rl: a finished wail/gail RUN_DIR whose final learned reward is frozen and used as
    the reward of a fresh, randomly initialised policy (no reward updates, no demonstrations),
    'survival' (1 per step alive, 0 absorbed), or 'env' (the environment's own reward with the
    MDP's termination: TRPO on the true task, what the policy step reaches at the run's budget;
    the absorbing setting has no effect)."""
    demo_subsample: int = 1
    """Keep every k-th state-action pair of each demonstration, from a random per-trajectory
    offset drawn from seed; a kept pair stands for k real steps in the expert occupancy (the
    absorbing weights keep the full lengths) and BC fits the kept pairs only. GAIL and the paper
    (Sec. 5, about 50 pairs per trajectory) use 20 on 1000-step MuJoCo trajectories; 1 = all."""

    def __post_init__(self):
        if self.algo == "rl" and self.bc_init_epochs is None:
            self.bc_init_epochs = 0  # algo rl trains a fresh policy: no BC initialisation
        fill_task_defaults(self, BASE_DEFAULTS, TASK_DEFAULTS)


#: Values of the task-dependent fields (``None`` in :class:`TrainConfig`) for every task that
#: ``TASK_DEFAULTS`` does not override (the MuJoCo settings).
BASE_DEFAULTS: dict[str, Any] = dict(steps=1_000_000, n_envs=16, steps_per_env=128, max_kl=0.01,
                                     lam=0.95, log_std_init=0.0,
                                     epsilon=0.01, bc_epochs=2000, bc_init_epochs=200,
                                     reward_lr=3e-4, gamma=0.99, entropy_weight=0.0,
                                     reward_minibatch=512, standardize=True, reward_steps=5)

#: The MuJoCo policy-step settings of earlier versions, by name, for the results pages: a run
#: whose config holds exactly these values ran on that policy step (the settings that differ
#: from today's defaults are then read against it, not against today's).
EARLIER_POLICY_STEPS: dict[str, dict[str, Any]] = {
    "16x320, λ 0.97, KL 0.02, log σ₀ −0.5 (until 2026-12-23)":
        dict(steps_per_env=320, lam=0.97, max_kl=0.02, log_std_init=-0.5),
}

#: Per-task values of task-dependent fields (used where the field is ``None``: not given).
TASK_DEFAULTS: dict[str, dict] = {
    # classic control: the paper's max KL 0.01 and random initial policy (measured: CartPole
    # WAIL reaches 500 in ~100k steps this way; with BC init + max KL 0.02 it was slower)
    # reward lr 1e-4: benchmarks/results/late_collapse.json (5/5 seeds keep the converged
    # policy against 3/5 at 3e-4)
    # lambda 0.97 and log-std -0.5 as before the MuJoCo policy step changed (not re-measured)
    "CartPole-v1": dict(n_envs=8, steps_per_env=128, steps=200_000, bc_epochs=200, max_kl=0.01,
                        bc_init_epochs=0, reward_lr=1e-4, lam=0.97, log_std_init=-0.5),
    "Acrobot-v1": dict(n_envs=8, steps_per_env=128, steps=300_000, epsilon=0.001, max_kl=0.01,
                       bc_init_epochs=0, lam=0.97, log_std_init=-0.5),
    "MountainCar-v0": dict(n_envs=8, steps_per_env=128, steps=500_000, epsilon=0.001,
                           max_kl=0.01, bc_init_epochs=0, lam=0.97, log_std_init=-0.5),
    "HalfCheetah-v5": dict(epsilon=0.001),
    # initial log-std -0.5, not 0: TRPO on Ant's true reward, 1M steps, seed 0, scored 0.090 at
    # log-std 0 and 0.770 at -0.5 with everything else the same (0.807 on the earlier policy
    # step; benchmarks/results/trpo_vs_sb3_runs/ant__*). A likely reason, not tested further:
    # at sigma = 1 the control cost of the 8 clipped action coordinates (0.5 |a|^2, 2.1 a step)
    # is twice the healthy reward 1 (at sigma = 0.61: 1.2), so early episodes pay to end
    "Ant-v5": dict(log_std_init=-0.5),
    # the paper's epsilon (Table tbl:wail_parameters), as HalfCheetah's and Reacher's; every
    # Humanoid run of the sweeps set it explicitly (reduced.toml)
    "Humanoid-v5": dict(epsilon=0.001),
    "Reacher-v5": dict(epsilon=0.001),
    # a finite MDP (continuous.finite_env): the MDP's discount, the tabular one-hot metric
    # (no standardisation), random initial policy
    "wail_ref/FiniteGarnet-v0": dict(gamma=0.9, standardize=False, bc_init_epochs=0, n_envs=8,
                                     steps_per_env=128, steps=200_000, max_kl=0.01,
                                     reward_minibatch=256, entropy_weight=0.1,
                                     reward_steps=50, lam=0.97, log_std_init=-0.5),
}


#: Options that ``--resume`` takes from the command line (all others come from the checkpoint).
RESUME_OPTIONS = ("steps", "bc_epochs", "progress")

#: Bytes per entry of the (n x n) matrices of one WAIL reward step on n + n samples: the
#: float64 ground cost and the intermediates of the dual objective and its gradient (measured
#: peak RSS growth: 42 bytes per entry at n = 6000, 47 at n = 4096).
REWARD_STEP_BYTES_PER_PAIR = 48

#: Largest accepted ``steps``: 10**10 environment steps, 133 times the paper's largest budget
#: (75M); at the few thousand steps per second of this code it already takes months.
MAX_STEPS = 10**10


def check_config(cfg: TrainConfig) -> TrainConfig:
    """Validate ``cfg`` and return it.

    Raises ``ValueError`` naming the field: a wrong type, a NaN / inf float, a seed outside
    ``0 <= seed <= 2**32 - 1``, an unknown ``env`` / ``algo`` / ``regularization``, a value
    out of range, ``steps`` above :data:`MAX_STEPS`, or (WAIL) a ``reward_minibatch`` whose
    (n x n) cost matrices need more bytes (about ``REWARD_STEP_BYTES_PER_PAIR * n**2``) than
    the memory limit of ``wail_ref`` (:func:`wail_ref._validation.memory_limit`: half the RAM,
    or ``WAIL_REF_MEMORY_LIMIT``), with ``wail_ref``'s message.
    """
    if not isinstance(cfg, TrainConfig):
        raise TypeError(f"cfg must be a TrainConfig, got {type(cfg).__name__}")
    check_fields(cfg)
    resolve_env_id(cfg.env)
    check_seed(cfg.seed)
    if cfg.algo not in ALGOS:
        raise ValueError(f"algo must be one of {', '.join(ALGOS)}; got {cfg.algo!r}")
    if cfg.regularization not in ("l2", "entropic"):
        raise ValueError(f"regularization must be 'l2' or 'entropic', got {cfg.regularization!r}")
    if cfg.absorbing_input not in ABSORBING_INPUTS:
        raise ValueError(f"absorbing_input must be one of {', '.join(ABSORBING_INPUTS)}; got "
                         f"{cfg.absorbing_input!r}")
    if cfg.bc_protocol not in BC_PROTOCOLS:
        raise ValueError(f"bc_protocol must be one of {', '.join(BC_PROTOCOLS)}; got "
                         f"{cfg.bc_protocol!r}")
    if cfg.cost_obs_groups:
        if cfg.algo not in ("wail", "gail"):
            raise ValueError(f"cost_obs_groups chooses what a WAIL / GAIL reward sees; algo "
                             f"{cfg.algo!r} learns no reward (rl keeps its reward_from run's)")
        parse_obs_groups(resolve_env_id(cfg.env), cfg.cost_obs_groups)
    if cfg.bc_protocol != "epochs" and cfg.algo != "bc":
        raise ValueError(f"bc_protocol {cfg.bc_protocol!r} is for algo bc; the BC "
                         f"initialisation of {cfg.algo} runs bc_init_epochs epochs")
    for name in ("demos", "n_envs", "steps_per_env", "reward_steps", "reward_minibatch",
                 "vf_minibatch", "bc_minibatch", "eval_episodes", "checkpoint_every",
                 "fvp_stride", "cg_iters", "monitor_every", "demo_subsample"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(cfg, name)}")
    for name in ("steps", "vf_epochs", "bc_epochs", "bc_init_epochs", "monitor_episodes",
                 "w1_every", "reference_steps", "entropy_weight"):
        if getattr(cfg, name) < 0:
            raise ValueError(f"{name} must be >= 0, got {getattr(cfg, name)}")
    for name in ("epsilon", "reward_lr", "vf_lr", "bc_lr", "max_kl"):
        if not getattr(cfg, name) > 0:
            raise ValueError(f"{name} must be > 0, got {getattr(cfg, name)}")
    if not (0 < cfg.gamma < 1 and 0 <= cfg.lam <= 1):
        raise ValueError(f"need 0 < gamma < 1 and 0 <= lam <= 1, got {cfg.gamma}, {cfg.lam}")
    if cfg.algo == "rl":
        if not cfg.reward_from:
            raise ValueError("algo rl needs reward_from (a finished wail/gail run "
                             "directory, 'survival' or 'env')")
        if cfg.bc_init_epochs:
            raise ValueError("algo rl trains a fresh policy: bc_init_epochs must be 0")
    elif cfg.reward_from:
        raise ValueError(f"reward_from is only used with algo rl, not {cfg.algo!r}")
    if cfg.steps > MAX_STEPS:
        raise ValueError(f"steps must be <= {MAX_STEPS} (10**10: at a few thousand environment "
                         f"steps per second a larger budget runs for months), got {cfg.steps}")
    if cfg.algo == "wail":
        n = cfg.reward_minibatch
        try:
            check_memory(REWARD_STEP_BYTES_PER_PAIR * n * n, "reward_minibatch",
                         f"each WAIL reward step on n + n = {n} + {n} samples holds (n x n) "
                         "cost matrices")
        except ValueError as e:
            if not str(e).startswith("reward_minibatch:"):
                raise  # a malformed WAIL_REF_MEMORY_LIMIT, named by its own message
            raise ValueError(f"{e}; use a smaller --reward-minibatch (default 512)") from None
    return cfg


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


def package_relative(p: str | Path) -> str:
    """``p`` relative to the directory that holds the ``continuous`` package (e.g.
    ``continuous/data/hopper/demos.npz``) when it lies inside it, else ``p`` unchanged: result
    files then carry no absolute paths of the machine they ran on."""
    root = Path(__file__).resolve().parents[1]
    try:
        return Path(p).resolve().relative_to(root).as_posix()
    except ValueError:  # outside the package tree (a user's file): keep it as given
        return str(p)


def normalized_score(ret: float, ref: dict | None) -> float | None:
    """(ret - random) / (expert - random) (paper Sec. 5: expert = 1, random = 0)."""
    if ref is None or ref["expert"] == ref["random"]:
        return None
    return (ret - ref["random"]) / (ref["expert"] - ref["random"])


class _Stop(KeyboardInterrupt):
    """Raised by the SIGINT / SIGTERM handlers of :class:`_StopSignals`."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _StopSignals:
    """Context manager: SIGINT and SIGTERM raise :class:`_Stop` inside it (installed
    explicitly, since a process started in the background with SIGINT ignored gets no Python
    handler); the previous handlers are restored on exit. A no-op outside the main thread."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self) -> _StopSignals:
        self.previous = {}
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self.previous[s] = signal.signal(s, self._raise)
        return self

    @staticmethod
    def _raise(signum, frame):
        raise _Stop(signum)

    def ignore(self) -> None:
        """Ignore further stop signals until exit (while the checkpoint is written)."""
        for s in self.previous:
            signal.signal(s, signal.SIG_IGN)

    def __exit__(self, *exc) -> None:
        for s, h in self.previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


class Trainer:
    """State of one run; :meth:`run` executes it (see module docstring)."""

    def __init__(self, cfg: TrainConfig, run_dir: Path | None, demos=None, reward_fn=None):
        """``demos``: in-memory :class:`~continuous.demos.Demonstrations` instead of the file;
        ``reward_fn``: a fixed reward ``(features, absorbing) -> (B,) array`` for the policy
        step instead of the learned one (the reward steps still run, unused). Both are hooks
        of :mod:`continuous.learners`; the CLI passes neither."""
        check_config(cfg)
        self.cfg, self.run_dir = cfg, run_dir
        torch.set_num_threads(1)
        self.spec = env_spec(cfg.env)
        self.frozen: FrozenReward | None = None
        if cfg.algo == "rl":
            self.frozen = (FrozenReward.survival() if cfg.reward_from == "survival"
                           else FrozenReward.environment() if cfg.reward_from == "env"
                           else FrozenReward.from_run(cfg.reward_from))
            if self.frozen.kind != "env" and self.frozen.absorbing != cfg.absorbing:
                raise ValueError(f"absorbing={cfg.absorbing} but the reward of "
                                 f"{cfg.reward_from} was learned with absorbing="
                                 f"{self.frozen.absorbing}")
        if demos is not None:
            demos.check_spec(self.spec)
            demo_file = None
            self.demos = demos.first(cfg.demos)
        else:
            demo_file = demo_path(cfg)
            self.demos = load_demos(demo_file, self.spec, cfg.demos)
        self.fixed_reward = reward_fn
        # the expert pairs the learner sees (k = 1: all of them, weight 1)
        self.demo_subsample = subsample_demos(self.demos, cfg.demo_subsample, cfg.seed)
        self.demo_file = demo_file
        seed_everything(cfg.seed)
        # no observation clipping: statistics updates are then exactly function-preserving
        # (ObsNormalizer.set_stats with preserve; docs/algorithms/trpo.md)
        self.policy = make_policy(self.spec, log_std_init=cfg.log_std_init, obs_clip=None)
        self.value = ValueNet(self.spec.obs_dim)
        # foreach: the same numbers as the default loop, fewer kernel launches
        self.vopt = torch.optim.Adam(self.value.parameters(), lr=cfg.vf_lr, foreach=True)
        d_feat = self.spec.obs_dim + self.spec.act_dim
        # the [s, a] columns the ground cost and the reward net see (None: all of them)
        self.cost_columns = cost_feature_columns(self.spec, cfg.cost_obs_groups)
        self.reward_net = ScalarNet((d_feat if self.cost_columns is None
                                     else len(self.cost_columns)) + 1)
        self.ropt = torch.optim.Adam(self.reward_net.parameters(), lr=cfg.reward_lr,
                                     foreach=True)
        self.expert = demo_samples(self.demos, self.spec, cfg.absorbing,
                                   self.demo_subsample.rows, self.demo_subsample.weights)
        reference = (random_reference_features(self.spec, cfg.reference_steps, cfg.seed)
                     if cfg.standardize and cfg.reference_steps > 1 else None)
        self.scaler = (FeatureScaler.from_samples(self.expert, reference) if cfg.standardize
                       else FeatureScaler.identity(d_feat))
        if self.cost_columns is not None:
            self.scaler = self.scaler.with_columns(self.cost_columns)
        self.absorbing_cost = (cfg.absorbing_cost if cfg.absorbing_cost >= 0 else
                               cfg.absorbing_cost_scale * expert_diameter(self.expert,
                                                                          self.scaler))
        if cfg.absorbing_input == "cost":
            self.scaler = dataclasses.replace(self.scaler, absorbing_flag=self.absorbing_cost)
        self.obs_rms = RunningMeanStd(self.spec.obs_dim)
        self.ret_rms = RunningMeanStd(1)
        self.ret_acc = np.zeros(cfg.n_envs)
        self.iteration = 0
        self.bc_epochs_done = 0
        self.recent_returns: list[float] = []
        self.sampler = Sampler(self.spec, cfg.n_envs, cfg.seed) if cfg.algo != "bc" else None
        self.bc_opt = torch.optim.Adam(self.policy.parameters(), lr=cfg.bc_lr)
        if cfg.algo == "bc" or cfg.bc_init_epochs > 0:
            # BC sees only expert states: normalise by their statistics
            self.obs_rms.update(self.demos.observations[self.demo_subsample.rows])
            self._set_obs_stats()
        self.wall_time = 0.0

    def _set_obs_stats(self) -> None:
        """Copy ``obs_rms`` into the policy, re-parameterising the first layers of the policy
        and the value net so that neither function changes (the trust region stays intact)."""
        self.policy.normalizer.set_stats(
            self.obs_rms.mean, self.obs_rms.var, self.obs_rms.count,
            preserve=(input_layer(self.policy), input_layer(self.value)))

    # ---------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        """Everything needed to continue exactly."""
        return copy.deepcopy({
            "policy": self.policy.state_dict(),
            "value": self.value.state_dict(),
            "value_optimizer": self.vopt.state_dict(),
            "reward_net": self.reward_net.state_dict(),
            "reward_optimizer": self.ropt.state_dict(),
            "bc_optimizer": self.bc_opt.state_dict(),
            "sampler": self.sampler.state_dict() if self.sampler else None,
            "obs_rms": dict(self.obs_rms.__dict__),
            "ret_rms": dict(self.ret_rms.__dict__),
            "ret_acc": self.ret_acc,
            "iteration": self.iteration,
            "bc_epochs_done": self.bc_epochs_done,
            "recent_returns": list(self.recent_returns),
            "wall_time": self.wall_time,
            "rng": rng_state(),
            "config": dataclasses.asdict(self.cfg),
            "demo_sha256": self.demo_sha256,
        })

    @functools.cached_property
    def demo_sha256(self) -> str:
        """SHA-256 of the demonstration file (stored in checkpoints; resume checks it);
        ``"in-memory"`` for demonstrations passed to the constructor."""
        return "in-memory" if self.demo_file is None else file_sha256(self.demo_file)

    def load_state_dict(self, st: dict) -> None:
        """Restore :meth:`state_dict`."""
        self.policy.load_state_dict(st["policy"])
        self.value.load_state_dict(st["value"])
        self.vopt.load_state_dict(st["value_optimizer"])
        self.reward_net.load_state_dict(st["reward_net"])
        self.ropt.load_state_dict(st["reward_optimizer"])
        self.bc_opt.load_state_dict(st["bc_optimizer"])
        if self.sampler is not None:
            self.sampler.load_state_dict(st["sampler"])
        self.obs_rms.__dict__.update(st["obs_rms"])
        self.ret_rms.__dict__.update(st["ret_rms"])
        self.ret_acc = np.array(st["ret_acc"])
        self.iteration = st["iteration"]
        self.bc_epochs_done = st["bc_epochs_done"]
        self.recent_returns = list(st["recent_returns"])
        self.wall_time = st["wall_time"]
        set_rng_state(st["rng"])

    def save(self, snapshot: dict | None = None) -> None:
        """Write ``checkpoint.pt`` atomically (``snapshot``: a previously taken state)."""
        atomic_torch_save(snapshot if snapshot is not None else self.state_dict(),
                          self.run_dir / "checkpoint.pt")

    # ---------------------------------------------------------------- one iteration
    @property
    def steps_done(self) -> int:
        """Environment steps used for training so far."""
        return self.sampler.total_steps if self.sampler else 0

    def _reward_fn(self):
        if self.fixed_reward is not None:
            return self.fixed_reward
        if self.frozen is not None:
            return self.frozen
        # the current reward net, evaluated the way a frozen one is (one route for both)
        return FrozenReward(self.cfg.algo, self.reward_net, self.scaler, self.cfg.absorbing)

    def _reward_step(self, batch) -> dict:
        """``reward_steps`` Adam steps on the reward (WAIL dual ascent / GAIL logistic loss)."""
        cfg, spec = self.cfg, self.spec
        m: dict = {}
        source = rollout_samples(batch, spec, cfg.absorbing)
        for _ in range(cfg.reward_steps):
            xs = source.sample(cfg.reward_minibatch)
            ys = self.expert.sample(cfg.reward_minibatch)
            if cfg.algo == "wail":
                obj = wail_dual_objective(self.reward_net, xs, ys, self.scaler, cfg.epsilon,
                                          cfg.regularization, self.absorbing_cost,
                                          truncate=cfg.absorbing)
                loss = -obj
            else:
                loss = gail_discriminator_loss(self.reward_net, xs, ys, self.scaler)
            self.ropt.zero_grad()
            loss.backward()
            self.ropt.step()
        with torch.no_grad():
            r_s = self.reward_net(reward_inputs(xs.features, xs.absorbing, self.scaler))
            r_t = self.reward_net(reward_inputs(ys.features, ys.absorbing, self.scaler))
            if cfg.algo == "wail":
                m["wail/dual_objective"] = float(-loss)
                m["wail/potential_gap"] = float(r_t.mean() - r_s.mean())
                m.update(self._wail_split_metrics(xs, ys, r_s, r_t))
            else:
                m["gail/disc_loss"] = float(loss)
                m["gail/policy_acc"] = float((r_s > 0).float().mean())
                m["gail/expert_acc"] = float((r_t < 0).float().mean())
            if cfg.log_cost_shares:  # monitoring: no random draw, no training number changes
                m.update(cost_shares(xs, ys, self.scaler,
                                     cost_feature_groups(spec, cfg.cost_obs_groups)))
        return m

    def adversarial_iteration(self) -> dict:
        """Sample, update the reward, take a TRPO step; returns the iteration's metrics."""
        cfg, spec = self.cfg, self.spec
        batch = self.sampler.collect(self.policy, cfg.steps_per_env)
        m: dict = {}
        if self.frozen is None:
            m.update(self._reward_step(batch))
        rewards, terminal_values = policy_rewards(self._reward_fn(), batch, spec, cfg.gamma,
                                                  cfg.absorbing)
        m["reward/mean"] = float(rewards.mean())
        m["reward/absorbing_value"] = float(terminal_values.flat[0]) if cfg.absorbing else 0.0
        if cfg.entropy_weight > 0:
            with torch.no_grad():
                o = torch.as_tensor(batch.obs.reshape(-1, spec.obs_dim), dtype=torch.float32)
                a = torch.as_tensor(batch.actions.reshape(o.shape[0], *batch.actions.shape[2:]))
                logp = self.policy.log_prob(o, a.long() if spec.discrete else a.float())
            rewards = rewards - cfg.entropy_weight * logp.numpy().reshape(rewards.shape)
        if cfg.scale_rewards:
            k = 1.0 / discounted_return_std(rewards, batch.dones, self.ret_acc, self.ret_rms,
                                            cfg.gamma)
            rewards, terminal_values = rewards * k, terminal_values * k
        upd = update_policy(
            self.policy, self.value, self.vopt, batch.obs, batch.actions, batch.next_obs,
            rewards, batch.terminated, batch.dones, terminal_values, cfg.gamma, cfg.lam,
            cfg.max_kl, cfg.damping, cfg.vf_epochs, cfg.vf_minibatch, fvp_stride=cfg.fvp_stride,
            cg_iters=cfg.cg_iters,
        )
        self.obs_rms.update(batch.obs.reshape(-1, spec.obs_dim))
        self._set_obs_stats()
        self.recent_returns = (self.recent_returns + list(batch.episode_returns))[-20:]
        m.update({
            "train/episode_return": float(np.mean(self.recent_returns))
            if self.recent_returns else None,
            "train/episode_length": float(np.mean(batch.episode_lengths))
            if batch.episode_lengths else None,
            "train/episodes": len(batch.episode_returns),
            "trpo/kl": upd.trpo.kl,
            "trpo/accepted": upd.trpo.accepted,
            "trpo/step_fraction": upd.trpo.step_fraction,
            "trpo/entropy": upd.trpo.entropy,
            "value/loss": upd.value_loss,
            "value/explained_variance": upd.explained_variance,
        })
        return m

    def _wail_split_metrics(self, xs, ys, r_s, r_t) -> dict:
        r"""The dual objective's real and absorbing parts, logged apart: absorbing masses of
        the minibatch, the exact W1 between the *real* policy and expert samples (each
        renormalised, same ground cost; POT's network simplex; every ``w1_every``-th iteration,
        counted from 0), the real-sample potential gap,
        the gap between real policy samples and the absorbing state, and the fraction of
        real pairs whose cost is truncated at twice the absorbing cost."""
        import ot

        out: dict = {"wail/abs_mass_policy": float(xs.absorbing.double().mean()),
                     "wail/abs_mass_expert": float(ys.absorbing.double().mean())}
        xr, yr = ~xs.absorbing, ~ys.absorbing
        if xr.any() and yr.any():
            sub = ground_cost(xs, ys, self.scaler, self.absorbing_cost,
                              truncate=self.cfg.absorbing)[xr][:, yr]
            a = np.full(int(xr.sum()), 1.0 / int(xr.sum()))
            b = np.full(int(yr.sum()), 1.0 / int(yr.sum()))
            if self.cfg.w1_every and self.iteration % self.cfg.w1_every == 0:
                out["wail/w1_real"] = float(ot.emd2(a, b, sub.numpy()))
            out["wail/potential_gap_real"] = float(r_t[yr].mean() - r_s[xr].mean())
            out["wail/cost_truncated_frac"] = (
                float((sub >= 2.0 * self.absorbing_cost - 1e-12).double().mean())
                if self.cfg.absorbing else 0.0)
        if self.cfg.absorbing and xr.any():
            r_abs = self.reward_net(reward_inputs(xs.features[:1] * 0, torch.ones(1, dtype=torch.bool),
                                                  self.scaler))
            out["wail/abs_potential_gap"] = float(r_s[xr].mean() - r_abs[0])
        return out

    def bc_iteration(self, epochs: int) -> dict:
        """``epochs`` epochs of behaviour cloning (``bc_protocol`` 'gail': the whole protocol,
        once; ``epochs`` unused)."""
        rows = self.demo_subsample.rows
        if self.cfg.bc_protocol == "gail":
            fit = fit_bc_validated(self.policy, self.bc_opt, self.demos.observations[rows],
                                   self.demos.actions[rows],
                                   generator=torch.Generator().manual_seed(self.cfg.seed))
            self.bc_epochs_done = 1  # the protocol ran
            return {"bc/loss": fit.losses[-1], "bc/epochs": 1, "bc/steps": len(fit.losses),
                    "bc/best_step": fit.best_step, "bc/val_error": min(fit.val_error),
                    "bc/val_error_initial": fit.val_error[0],
                    "bc/train_pairs": len(fit.train_rows), "bc/val_pairs": len(fit.val_rows)}
        losses = fit_bc(self.policy, self.bc_opt, self.demos.observations[rows],
                        self.demos.actions[rows], epochs, self.cfg.bc_minibatch)
        self.bc_epochs_done += epochs
        return {"bc/loss": losses[-1], "bc/epochs": self.bc_epochs_done}

    # ---------------------------------------------------------------- the loop
    def run(self) -> dict:
        """Train until the budget is spent, then evaluate and write ``results.json``.

        SIGINT (Ctrl-C) or SIGTERM, during training or the final evaluation: the checkpoint of
        the last completed iteration is saved, the resume command printed to stderr, and
        ``SystemExit(128 + signal number)`` raised (130 for SIGINT, 143 for SIGTERM). The
        handlers are installed here (main thread only) and the previous ones restored after.
        """
        cfg = self.cfg
        metrics_path = self.run_dir / "metrics.jsonl"
        _truncate_metrics(metrics_path, self.iteration)
        is_bc = cfg.algo == "bc"
        bc_chunk = max(1, cfg.bc_epochs // 20)
        batch = cfg.n_envs * cfg.steps_per_env
        # whole iterations; BC: epochs, or one run of GAIL's protocol
        total = ((1 if cfg.bc_protocol == "gail" else cfg.bc_epochs) if is_bc
                 else -(-cfg.steps // batch) * batch)
        if not is_bc and total != cfg.steps and self.iteration == 0 and (
                cfg.steps != TrainConfig(env=cfg.env).steps):  # not the task's default
            # said once, for a budget the user chose (the default's rounding is in --help)
            print(f"note: steps={cfg.steps} is rounded up to {total}: training runs whole "
                  f"iterations of n_envs * steps_per_env = {batch} steps", file=sys.stderr)
        # what a stop saves: the state after the last whole iteration (before BC init at first)
        self._snapshot = self.state_dict()
        phase = "training"
        with _StopSignals() as stop:
            try:
                if not is_bc and cfg.bc_init_epochs > 0 and self.iteration == 0:
                    self.bc_iteration(cfg.bc_init_epochs)
                self._train_loop(metrics_path, is_bc, bc_chunk, total)
                self.save(self._snapshot)
                phase = "the final evaluation"
                return self.finish()
            except KeyboardInterrupt as e:
                stop.ignore()  # a second signal must not interrupt the checkpoint write
                snapshot = self._snapshot
                self.save(snapshot)
                signum = getattr(e, "signum", signal.SIGINT)
                done = ("training is complete, the final evaluation did not run"
                        if phase != "training" else
                        f"checkpoint saved at iteration {snapshot['iteration']}")
                print(f"\n{signal.Signals(signum).name} during {phase}: {done}; "
                      f"run directory {self.run_dir}; continue with\n"
                      f"  python -m continuous.train --resume {shlex.quote(str(self.run_dir))}",
                      file=sys.stderr)
                raise SystemExit(128 + signum) from None

    def _train_loop(self, metrics_path: Path, is_bc: bool, bc_chunk: int, total: int) -> None:
        """The iterations of :meth:`run`; ``self._snapshot`` is the state after the last
        completed one (metrics line written)."""
        cfg = self.cfg
        bar = None
        if cfg.progress:
            from tqdm import tqdm

            bar = tqdm(total=total, initial=self.bc_epochs_done if is_bc else self.steps_done,
                       unit=("run" if cfg.bc_protocol == "gail" else "epoch") if is_bc
                       else "step", dynamic_ncols=True,
                       desc=f"{short_name(self.spec.env_id)} {cfg.algo}")
        try:
            with open(metrics_path, "a") as mf:
                while (self.bc_epochs_done < total) if is_bc else (
                        self.steps_done < cfg.steps):
                    t0 = time.time()
                    s0 = self.steps_done
                    if is_bc:
                        m = self.bc_iteration(min(bc_chunk, cfg.bc_epochs - self.bc_epochs_done))
                    else:
                        m = self.adversarial_iteration()
                    self.iteration += 1
                    dt = time.time() - t0
                    self.wall_time += dt
                    if cfg.monitor_episodes > 0 and (
                            self.iteration % cfg.monitor_every == 0 or is_bc):
                        ev = evaluate(self.policy, self.spec, cfg.monitor_episodes,
                                      seed=10_000 + self.iteration)
                        m["eval/return_mean"] = ev.mean
                    rec = {"iteration": self.iteration, "steps": self.steps_done, **m,
                           "time/iteration_s": dt,
                           "time/steps_per_s": (self.steps_done - s0) / dt if dt > 0 else None,
                           "time/wall_s": self.wall_time}
                    mf.write(json.dumps(rec) + "\n")
                    mf.flush()
                    snapshot = self.state_dict()
                    self._snapshot = snapshot
                    if self.iteration % cfg.checkpoint_every == 0:
                        self.save(snapshot)
                    if bar is not None:
                        bar.update((m["bc/epochs"] - bar.n) if is_bc else (self.steps_done - s0))
                        post = {}
                        if rec.get("time/steps_per_s"):
                            post["sps"] = f"{rec['time/steps_per_s']:.0f}"
                        if m.get("train/episode_return") is not None:
                            post["ret"] = f"{m['train/episode_return']:.1f}"
                        if "wail/dual_objective" in m:
                            post["W"] = f"{m['wail/dual_objective']:.3f}"
                        if "gail/disc_loss" in m:
                            post["D"] = f"{m['gail/disc_loss']:.3f}"
                        if "bc/loss" in m:
                            post["nll"] = f"{m['bc/loss']:.3f}"
                        if "eval/return_mean" in m:
                            post["eval"] = f"{m['eval/return_mean']:.1f}"
                        bar.set_postfix(post)
        finally:
            if bar is not None:
                bar.close()

    def finish(self) -> dict:
        """Final evaluation, learned reward saved, ``results.json`` written."""
        cfg = self.cfg
        ev = evaluate(self.policy, self.spec, cfg.eval_episodes, seed=5_000_000 + cfg.seed)
        ref = expert_reference(cfg.env)
        results = {
            "env_id": self.spec.env_id,
            "algo": cfg.algo,
            "demos": cfg.demos,
            "seed": cfg.seed,
            "steps": self.steps_done,
            "iterations": self.iteration,
            "wall_time_s": self.wall_time,
            "eval_return_mean": ev.mean,
            "eval_return_std": ev.std,
            "eval_episodes": len(ev.returns),
            "eval_length_mean": float(np.mean(ev.lengths)),
            "normalized_score": normalized_score(ev.mean, ref),
            "reference": ref,
            "demo_file": None if self.demo_file is None else package_relative(self.demo_file),
            "demo_return_mean": float(np.mean(self.demos.returns)),
        }
        if ref is None:
            results["note"] = "no shipped stats.json: normalized score unavailable"
        atomic_torch_save({"policy": self.policy.state_dict(), "obs_clip": None,
                           "reward_net": self.reward_net.state_dict(),
                           "scaler": self.scaler.state_dict(),
                           "env_id": self.spec.env_id, "algo": cfg.algo},
                          self.run_dir / "final_model.pt")
        atomic_write_json(results, self.run_dir / "results.json")
        if self.sampler is not None:
            self.sampler.close()
        return results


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
        FrozenReward.from_run(cfg.reward_from)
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
    cfg = TrainConfig(**({k: v for k, v in st["config"].items() if k in known} | overrides))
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
