"""The run configuration: :class:`TrainConfig`, the task defaults and :func:`check_config`.

Needs no torch (only numpy, gymnasium's registry and the package's I/O helpers), so the sweep's
grid parser and the results pages read and check configurations without importing the
training code. :mod:`continuous.train` re-exports every name here.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from continuous._io import check_fields, check_seed
from continuous.envs import fill_task_defaults, resolve_env_id
from continuous.obs_groups import parse_obs_groups
from wail_ref._validation import check_memory

#: Values of ``TrainConfig.algo``.
ALGOS = ("wail", "gail", "bc", "rl")
#: TrainConfig.bc_protocol values (continuous.rl.bc: fit_bc, fit_bc_validated)
BC_PROTOCOLS = ("epochs", "gail")
#: Values of ``TrainConfig.absorbing_input`` (continuous.rewards.reward_inputs).
ABSORBING_INPUTS = ("flag", "cost")
#: Values of ``TrainConfig.cost_route`` (continuous.rewards.ground_cost's ``route``).
COST_ROUTES = ("direct", "matmul")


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
    policy_hidden: str = "100,100"
    """Hidden widths of the policy and value nets, comma-separated (paper Sec. 5: two tanh
    layers of 100; stable-baselines3's MlpPolicy: 64,64)."""
    policy_init: str = "torch"
    """Initialisation of the policy and value nets: 'torch' (PyTorch's default, the policy's
    last layer scaled by 0.01) or 'orthogonal' (stable-baselines3's: orthogonal weights of gain
    sqrt 2 on hidden layers, 0.01 on the policy's output, 1 on the value's; zero biases)."""
    entropy_weight: float | None = None
    """lambda of Eq. (policy_gradient): the reward is r - lambda log pi_old(a|s). Per step, so it
    is the MaxEnt temperature; wail_ref's entropy_weight lambda corresponds to
    lambda / (1 - gamma) here (wail_ref.temperature_for; continuous.learners converts)."""
    scale_rewards: bool = True
    """Divide learned rewards by the running std of the discounted return (positive scaling:
    the optimal policy is unchanged)."""
    obs_norm_warmup: int | None = None
    """Steps per environment of one rollout of the fresh policy, before the first update of a
    run without BC initialisation (``algo rl``; ``bc_init_epochs 0``), whose observations set
    the normaliser's statistics directly (not function-preserving), so that the fresh policy
    and value nets read standardised observations from their first update, as under sb3's
    ``VecNormalize``; the rollout counts towards ``steps`` and is not trained on. 0 (every run
    made before the option existed): the statistics start at mean 0 and variance 1. Not given:
    one rollout (``steps_per_env``) where the statistics updates are plain
    (``obs_norm_preserve`` False) and nothing else sets them first (no BC initialisation, which
    sets them from the expert's states; not ``algo bc``), else 0. Measured on the true reward,
    1M steps (docs/results/policy_step.md): plain updates without the warm-up gain nothing on
    Walker2d (label ``fast_plainstats``, 0.707 against ``fast``'s 0.730, 10 seeds; sb3-contrib
    0.869) and are behind ``fast`` by mean on Hopper (0.786, 5 seeds, against 1.022, 3 seeds);
    with it they are level with sb3-contrib (``fast_obsnorm``: 0.863 and 0.987); with function-preserving updates
    the warm-up alone changed nothing measurable (``fast_warmup``, Walker2d, 3 seeds)."""
    obs_norm_preserve: bool | None = None
    """Whether an update of the observation statistics re-parameterises the first layers of
    the policy and value nets so that their functions are unchanged (True: the trust region
    holds; every run made before the option existed) or only moves the statistics (False, as
    sb3's VecNormalize: the inputs stay standardised as the state distribution drifts, and each
    update moves the policy outside the KL check). Task-dependent: False on Walker2d, where it
    was measured ahead for WAIL and GAIL (1 demonstration, every 20th pair, 1M steps, 10 seeds)
    and, with the warm-up (obs_norm_warmup), on the true reward, and on Hopper, where it was
    behind in no cell (WAIL level, GAIL ahead by mean but undecided; with the warm-up the true
    reward level); True elsewhere (Ant: behind on the
    true reward; HalfCheetah: undecided; Humanoid, Reacher, classic control: not measured).
    docs/algorithms/trpo.md, "The default since 2026-12-25"."""
    epsilon: float | None = None
    """OT regularisation epsilon (paper's WAIL table: 0.01 for Hopper/Walker/CartPole).
    Task-dependent."""
    regularization: str = "l2"
    """Omega: l2 (paper) or entropic."""
    cost_route: str = "direct"
    """How WAIL's reward step computes the ground cost's Euclidean distances
    (:func:`continuous.rewards.ground_cost`): 'direct' (differences, then the norm: exact
    zeros and symmetry; every committed run) or 'matmul' (:math:`|x|^2 + |y|^2 - 2 x^\top y`
    through BLAS: the same distances to about 1e-12, several times faster at Humanoid's 365
    features, docs/results/speed.md; other rounding: in the 3-iteration Hopper reference run
    every training number came out bit-identical and only the W1 monitor moved, by 1e-16, but
    a long run may round one step differently and then become another run than 'direct')."""
    reward_lr: float | None = None
    """Adam learning rate of the reward / discriminator (paper: 0.01, too large for Adam on
    our batch sizes; CartPole 1e-4: at 3e-4 the potential re-fits minibatch noise once the
    measures match and 2 of 5 seeds lost a converged policy, studies.late_collapse)."""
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
    reward_inputs and docs/results/survival_trap.md."""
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
    mean action, scored every 1000 steps; continuous.rl.bc.fit_bc_validated, split and minibatches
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
        if self.obs_norm_warmup is None:
            self.obs_norm_warmup = default_obs_norm_warmup(self)
        if isinstance(self.policy_hidden, (tuple, list)):  # (64, 64) as given in Python
            self.policy_hidden = ",".join(str(n) for n in self.policy_hidden)


#: :func:`default_obs_norm_warmup`'s rule in words, for ``--help``.
OBS_NORM_WARMUP_RULE = ("steps_per_env where obs_norm_preserve is False and no BC "
                        "initialisation sets the statistics; else 0")


def default_obs_norm_warmup(cfg: TrainConfig) -> int:
    """``obs_norm_warmup`` where it is not given (:data:`OBS_NORM_WARMUP_RULE`): plain
    statistics updates need statistics to start from; BC sets them from the expert's states, a
    run from a fresh policy (``algo`` not ``bc``, ``bc_init_epochs`` 0) from one rollout of it
    (``steps_per_env`` steps). Function-preserving updates need none."""
    fresh = cfg.algo != "bc" and not cfg.bc_init_epochs
    return cfg.steps_per_env if fresh and cfg.obs_norm_preserve is False else 0


#: Values of the task-dependent fields (``None`` in :class:`TrainConfig`) for every task that
#: ``TASK_DEFAULTS`` does not override (the MuJoCo settings).
BASE_DEFAULTS: dict[str, Any] = dict(steps=1_000_000, n_envs=16, steps_per_env=128, max_kl=0.01,
                                     lam=0.95, log_std_init=0.0,
                                     epsilon=0.01, bc_epochs=2000, bc_init_epochs=200,
                                     reward_lr=3e-4, gamma=0.99, entropy_weight=0.0,
                                     reward_minibatch=512, standardize=True, reward_steps=5,
                                     obs_norm_preserve=True)

#: The :class:`TrainConfig` fields that make a run's policy step: two runs with equal values
#: train their policy with the same TRPO, from the same kind of network, on the same
#: observation normalisation (width, initialisation and normalisation: the policy-step
#: benchmark's variants differ in these alone, and must not be pooled with the defaults as a
#: reference; report.decisions matches TRPO references on them).
POLICY_STEP_FIELDS = ("n_envs", "steps_per_env", "gamma", "lam", "max_kl", "damping",
                      "cg_iters", "fvp_stride", "vf_lr", "vf_epochs", "vf_minibatch",
                      "log_std_init", "policy_hidden", "policy_init", "obs_norm_warmup",
                      "obs_norm_preserve")

#: The MuJoCo policy-step settings of earlier versions, by name, for the results pages: a run
#: whose config holds exactly these values ran on that policy step (the settings that differ
#: from today's defaults are then read against it, not against today's).
EARLIER_POLICY_STEPS: dict[str, dict[str, Any]] = {
    "16x320, λ 0.97, KL 0.02, log σ₀ −0.5 (until 2026-12-23)":
        dict(steps_per_env=320, lam=0.97, max_kl=0.02, log_std_init=-0.5,
             obs_norm_preserve=True),
    # Hopper and Walker2d only (elsewhere the function-preserving updates are still the
    # default); the entry above, checked first, names the older step's runs
    "16x128, function-preserving observation statistics (until 2026-12-25)":
        dict(obs_norm_preserve=True),
}

#: Fields added to :class:`TrainConfig` after committed runs were made, with the value that
#: every run made before the field existed ran on. A stored configuration (a run's
#: ``config.json``, a checkpoint, a benchmark's ``settings``) that lacks such a field is read
#: with this value, not with today's default (:func:`stored_config_fields`), so that changing a
#: default never re-labels an older run as one of today's. A field added later whose default
#: may change belongs here from the start.
VALUES_BEFORE_FIELD: dict[str, Any] = {"obs_norm_warmup": 0, "obs_norm_preserve": True}


def stored_config_fields(stored: dict[str, Any], *, drop_unknown: bool = False
                         ) -> dict[str, Any]:
    """The fields of a stored configuration as a run made with them would see them: ``stored``
    with every field of :data:`VALUES_BEFORE_FIELD` that it lacks set to the value that runs
    made before the field existed ran on (fields it holds are kept as stored). With
    ``drop_unknown``, keys that are not :class:`TrainConfig` fields (settings a later version
    removed) are left out; otherwise they stay, and ``TrainConfig(**...)`` refuses them.
    Every reader of a stored configuration builds its :class:`TrainConfig` through this (or
    :func:`stored_config`)."""
    if not isinstance(stored, dict):
        raise TypeError(f"stored configuration must be a dict, got {type(stored).__name__}")
    out = dict(stored)
    if drop_unknown:
        known = {fl.name for fl in fields(TrainConfig)}
        out = {k: v for k, v in out.items() if k in known}
    return {k: v for k, v in VALUES_BEFORE_FIELD.items() if k not in out} | out


def stored_config(stored: dict[str, Any], *, drop_unknown: bool = False) -> TrainConfig:
    """:class:`TrainConfig` of a stored configuration (:func:`stored_config_fields`; the
    task-dependent fields it lacks at its task's values, as on construction). Raises
    ``TypeError`` for a key that is no field (unless ``drop_unknown``)."""
    return TrainConfig(**stored_config_fields(stored, drop_unknown=drop_unknown))


#: Per-task values of task-dependent fields (used where the field is ``None``: not given).
TASK_DEFAULTS: dict[str, dict] = {
    # classic control: the paper's max KL 0.01 and random initial policy (measured: CartPole
    # WAIL reaches 500 in ~100k steps this way; with BC init + max KL 0.02 it was slower)
    # reward lr 1e-4: studies/late_collapse/late_collapse.json (5/5 seeds keep the converged
    # policy against 3/5 at 3e-4)
    # lambda 0.97 and log-std -0.5 as before the MuJoCo policy step changed (not re-measured)
    "CartPole-v1": dict(n_envs=8, steps_per_env=128, steps=200_000, bc_epochs=200, max_kl=0.01,
                        bc_init_epochs=0, reward_lr=1e-4, lam=0.97, log_std_init=-0.5),
    "Acrobot-v1": dict(n_envs=8, steps_per_env=128, steps=300_000, epsilon=0.001, max_kl=0.01,
                       bc_init_epochs=0, lam=0.97, log_std_init=-0.5),
    "MountainCar-v0": dict(n_envs=8, steps_per_env=128, steps=500_000, epsilon=0.001,
                           max_kl=0.01, bc_init_epochs=0, lam=0.97, log_std_init=-0.5),
    # plain observation-statistics updates (as sb3's VecNormalize) on the two headline tasks:
    # 1 demonstration, every 20th pair, 1M steps, the same 10 seeds
    # (benchmarks/results/plain_obs_statistics.json against hopper_ten_seeds.json and
    # walker_ten_seeds.json): Walker2d WAIL 0.867 against 0.775, GAIL 0.602 against 0.332, both
    # ahead (Mann-Whitney p 0.014, 0.011); Hopper WAIL 0.955 against 0.952, GAIL 0.881 against
    # 0.721 (p 0.14): behind in no cell; on the true reward, with the warm-up that a run from a
    # fresh policy then takes (obs_norm_warmup), level with sb3-contrib on both
    # (docs/results/policy_step.md, label fast_obsnorm). Ant keeps the function-preserving updates (0.677 against
    # 0.866 on its true reward, 3 seeds), HalfCheetah too while undecided (0.256 against 0.197,
    # 5 seeds, interval across 0)
    "Hopper-v5": dict(obs_norm_preserve=False),
    "Walker2d-v5": dict(obs_norm_preserve=False),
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


#: Values of ``TrainConfig.policy_init`` (continuous.networks.INITS; repeated here so that
#: this module needs no torch).
POLICY_INITS = ("torch", "orthogonal")


def parse_hidden(text: str, name: str = "policy_hidden") -> tuple[int, ...]:
    """``"64,64"`` -> ``(64, 64)``; ``ValueError`` naming ``name`` unless every entry is a
    positive integer (at least one)."""
    try:
        sizes = tuple(int(x) for x in str(text).split(","))
    except ValueError:
        sizes = ()
    if not sizes or min(sizes) < 1:
        raise ValueError(f"{name} must be comma-separated positive layer widths such as "
                         f"'100,100', got {text!r}")
    return sizes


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
    if cfg.cost_route not in COST_ROUTES:
        raise ValueError(f"cost_route must be one of {', '.join(COST_ROUTES)}; got "
                         f"{cfg.cost_route!r}")
    if cfg.absorbing_input not in ABSORBING_INPUTS:
        raise ValueError(f"absorbing_input must be one of {', '.join(ABSORBING_INPUTS)}; got "
                         f"{cfg.absorbing_input!r}")
    if cfg.policy_init not in POLICY_INITS:
        raise ValueError(f"policy_init must be one of {', '.join(POLICY_INITS)}; got "
                         f"{cfg.policy_init!r}")
    parse_hidden(cfg.policy_hidden)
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
                 "w1_every", "reference_steps", "entropy_weight", "obs_norm_warmup"):
        if getattr(cfg, name) < 0:
            raise ValueError(f"{name} must be >= 0, got {getattr(cfg, name)}")
    for name in ("epsilon", "reward_lr", "vf_lr", "bc_lr", "max_kl"):
        if not getattr(cfg, name) > 0:
            raise ValueError(f"{name} must be > 0, got {getattr(cfg, name)}")
    if not (0 < cfg.gamma < 1 and 0 <= cfg.lam <= 1):
        raise ValueError(f"need 0 < gamma < 1 and 0 <= lam <= 1, got {cfg.gamma}, {cfg.lam}")
    if cfg.obs_norm_warmup and (cfg.bc_init_epochs or cfg.algo == "bc"):
        raise ValueError("obs_norm_warmup is for runs that start from a fresh policy: BC sets "
                         "the observation statistics from the expert's states (algo "
                         f"{cfg.algo!r}, bc_init_epochs {cfg.bc_init_epochs}); use "
                         "bc_init_epochs 0 or obs_norm_warmup 0")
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
