r"""The paper's experiment numbers, transcribed (Xiao et al. 2019, Appendices A and C).

Every value below is copied by hand from the paper's LaTeX source; each block names the table
it comes from. Nothing here is computed except :func:`normalized` and :func:`paper_normalized`,
which turn a return into the paper's scale (expert 1, random 0; Sec. 5 "Results"):

.. math::
    \text{score}(R) = \frac{R - R_{\text{random}}}{R_{\text{expert}} - R_{\text{random}}},

with the paper's **own** expert and random returns (Table ``tbl:trpo_environment``), not ours.

What differs from this project (so that the two scales are not mistaken for one):

* **environment versions**: the paper ran gym ``CartPole-v1``, ``Acrobot-v1``,
  ``MountainCar-v0`` and the MuJoCo ``*-v2`` tasks (:data:`PAPER_ENV_IDS`); we run gymnasium
  ``*-v5`` (:data:`OUR_ENV_IDS`);
* **episode length**: Table ``tbl:trpo_parameters`` gives max. 500 steps on the three classic
  tasks and 2000 on every MuJoCo task (Reacher included); ours are the gymnasium limits, 1000 on
  the MuJoCo locomotion tasks, 50 on Reacher, 500 on CartPole and Acrobot, 200 on MountainCar
  (:data:`PAPER_MAX_EPISODE_STEPS`, :data:`OUR_MAX_EPISODE_STEPS`). Returns are therefore not comparable across the two; only
  the normalised scores are, and even those only loosely (different experts, horizons and
  budgets);
* **the ±**: the paper's ± are the std of the return over its 50 evaluation trajectories of one
  trained policy (Appendix C: "averaging the rewards of the randomly sampled 50 trajectories");
  the paper states no number of seeds.

Symbols: ``task`` is our short task name (``continuous.envs.ENV_IDS``); ``method`` is ``"bc"``,
``"gail"``, ``"wail"``, or ``"gail_entropy"`` (GAIL with causal entropy :math:`\lambda = 0.001`,
a column of Table ``tbl:fullexp_reacher`` only); ``demos`` is the number of expert trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "FULLEXP",
    "FULLEXP_REACHER",
    "METHODS",
    "OUR_ENV_IDS",
    "OUR_MAX_EPISODE_STEPS",
    "PAPER_ENV_IDS",
    "PAPER_MAX_EPISODE_STEPS",
    "REFERENCES",
    "TASKS",
    "TRPO_PARAMETERS",
    "WAIL_PARAMETERS",
    "Reference",
    "Return",
    "TrpoParameters",
    "WailParameters",
    "normalized",
    "paper_budget",
    "paper_demo_counts",
    "paper_methods",
    "paper_normalized",
    "paper_return",
]


@dataclass(frozen=True)
class Return:
    """A return as the paper prints it: ``mean ± std`` (std over 50 evaluation trajectories)."""

    mean: float
    std: float


@dataclass(frozen=True)
class Reference:
    """One row of Table ``tbl:trpo_environment``: state / action dimensions and the returns of
    a random and of the expert policy (each over 50 trajectories)."""

    state_dim: int
    action_dim: int
    random: Return
    expert: Return


@dataclass(frozen=True)
class TrpoParameters:
    """One row of Table ``tbl:trpo_parameters`` (the experts' TRPO; Sec. 5: the imitators' TRPO
    steps use "the same" parameters and environment interactions). ``tau`` is GAE's lambda."""

    batch_size: int
    iterations: int
    gamma: float
    tau: float
    max_episode_steps: int
    max_kl: float
    damping: float


@dataclass(frozen=True)
class WailParameters:
    """One row of Table ``tbl:wail_parameters`` (ground cost Euclidean and regularisation
    :math:`L_2` in every row)."""

    iterations: int
    epsilon: float
    learning_rate: float


#: The nine tasks, in the row order of Table tbl:trpo_environment.
TASKS = ("cartpole", "acrobot", "mountaincar", "hopper", "walker", "halfcheetah", "ant",
         "humanoid", "reacher")

#: Methods of Tables tbl:fullexp (bc, gail, wail) and tbl:fullexp_reacher (+ gail_entropy).
METHODS = ("bc", "gail", "wail", "gail_entropy")

#: The paper's environments (Table tbl:trpo_environment, first column).
PAPER_ENV_IDS = {
    "cartpole": "CartPole-v1", "acrobot": "Acrobot-v1", "mountaincar": "MountainCar-v0",
    "hopper": "Hopper-v2", "walker": "Walker2d-v2", "halfcheetah": "HalfCheetah-v2",
    "ant": "Ant-v2", "humanoid": "Humanoid-v2", "reacher": "Reacher-v2",
}

#: Ours (continuous.envs.ENV_IDS): gymnasium v5 for MuJoCo; the classic tasks keep their ids.
OUR_ENV_IDS = {
    "cartpole": "CartPole-v1", "acrobot": "Acrobot-v1", "mountaincar": "MountainCar-v0",
    "hopper": "Hopper-v5", "walker": "Walker2d-v5", "halfcheetah": "HalfCheetah-v5",
    "ant": "Ant-v5", "humanoid": "Humanoid-v5", "reacher": "Reacher-v5",
}

#: The task as the pages name it: its gymnasium id without the version ("Walker2d").
TASK_NAMES = {t: env_id.split("-")[0] for t, env_id in OUR_ENV_IDS.items()}

#: Ours: the TimeLimit of each gymnasium id (``gymnasium.spec(id).max_episode_steps``).
OUR_MAX_EPISODE_STEPS = {
    "cartpole": 500, "acrobot": 500, "mountaincar": 200, "hopper": 1000, "walker": 1000,
    "halfcheetah": 1000, "ant": 1000, "humanoid": 1000, "reacher": 50,
}

# Table tbl:trpo_environment ("Environments details and performance of both random and expert
# policies"): state dim., action dim., random policy performance, expert performance.
REFERENCES = {
    "cartpole": Reference(4, 2, Return(23.10, 12.69), Return(500.00, 0.00)),
    "acrobot": Reference(6, 3, Return(-494.72, 30.21), Return(-69.04, 5.06)),
    "mountaincar": Reference(2, 3, Return(-500.00, 0.00), Return(-98.38, 7.63)),
    "hopper": Reference(11, 3, Return(17.68, 12.17), Return(7089.25, 6.55)),
    "walker": Reference(17, 6, Return(1.04, 6.33), Return(8281.99, 102.76)),
    "halfcheetah": Reference(17, 6, Return(-1321.26, 85.45), Return(8777.48, 135.39)),
    "ant": Reference(111, 8, Return(-489.26, 1392.61), Return(7580.65, 1279.01)),
    "humanoid": Reference(376, 17, Return(103.72, 34.73), Return(8266.71, 3340.75)),
    "reacher": Reference(11, 2, Return(-4370.74, 128.50), Return(-231.18, 214.45)),
}

# Table tbl:trpo_parameters ("TRPO training parameters"): batch size, iterations, gamma, tau,
# max. episode steps, max. KL, damping.
TRPO_PARAMETERS = {
    "cartpole": TrpoParameters(20000, 200, 0.99, 0.99, 500, 0.01, 0.01),
    "acrobot": TrpoParameters(20000, 200, 0.99, 0.99, 500, 0.01, 0.01),
    "mountaincar": TrpoParameters(20000, 200, 0.99, 0.99, 500, 0.01, 0.01),
    "hopper": TrpoParameters(50000, 500, 0.995, 0.99, 2000, 0.01, 0.01),
    "walker": TrpoParameters(50000, 500, 0.995, 0.99, 2000, 0.01, 0.01),
    "halfcheetah": TrpoParameters(50000, 500, 0.995, 0.97, 2000, 0.01, 0.01),
    "ant": TrpoParameters(50000, 500, 0.995, 0.97, 2000, 0.01, 0.01),
    "humanoid": TrpoParameters(50000, 1500, 0.995, 0.97, 2000, 0.01, 0.01),
    "reacher": TrpoParameters(50000, 200, 0.99, 0.95, 2000, 0.01, 0.01),
}

#: Max. episode steps of Table tbl:trpo_parameters (the paper's horizon; ours differ, see above).
PAPER_MAX_EPISODE_STEPS = {k: v.max_episode_steps for k, v in TRPO_PARAMETERS.items()}

# Table tbl:wail_parameters ("Training parameters for WAIL"): iterations, reg. value epsilon,
# learning rate alpha (ground cost Euclidean, regularisation L2 in every row). The Ant epsilon
# is typeset "$0.0	1$" (a tab inside the number) in the source; read as 0.01.
WAIL_PARAMETERS = {
    "cartpole": WailParameters(200, 0.01, 0.01),
    "acrobot": WailParameters(200, 0.001, 0.01),
    "mountaincar": WailParameters(200, 0.001, 0.01),
    "hopper": WailParameters(500, 0.01, 0.01),
    "walker": WailParameters(500, 0.01, 0.01),
    "halfcheetah": WailParameters(500, 0.001, 0.01),
    "ant": WailParameters(1500, 0.01, 0.01),
    "humanoid": WailParameters(1500, 0.001, 0.01),
    "reacher": WailParameters(200, 0.001, 0.01),
}


def _table(rows, methods):
    """``{task: {demos: {method: Return}}}`` from rows ``(task, demos, (mean, std), ...)``."""
    out: dict[str, dict[int, dict[str, Return]]] = {}
    for task, demos, *cells in rows:
        if len(cells) != len(methods):
            raise ValueError(f"{task}, {demos}: {len(cells)} cells for {len(methods)} methods")
        out.setdefault(task, {})[demos] = {
            m: Return(float(mean), float(std)) for m, (mean, std) in zip(methods, cells,
                                                                          strict=True)}
    return out


# Table tbl:fullexp ("Experiment results for BC, GAIL and WAIL on robotic control tasks"),
# row by row as typeset: task, dataset size, BC, GAIL, WAIL (each mean, std).
_FULLEXP_ROWS = (
    ("cartpole", 1, (500.00, 0.00), (500.00, 0.00), (500.00, 0.00)),
    ("cartpole", 4, (500.00, 0.00), (500.00, 0.00), (500.00, 0.00)),
    ("cartpole", 7, (500.00, 0.00), (486.70, 26.60), (500.00, 0.00)),
    ("cartpole", 10, (500.00, 0.00), (500.00, 0.00), (481.80, 54.60)),
    ("mountaincar", 1, (-106.81, 15.22), (-100.10, 5.59), (-119.40, 3.41)),
    ("mountaincar", 4, (-111.52, 21.20), (-99.70, 5.66), (-100.20, 5.56)),
    ("mountaincar", 7, (-108.29, 26.33), (-100.00, 5.87), (-103.90, 4.04)),
    ("mountaincar", 10, (-107.97, 16.37), (-101.20, 5.36), (-104.10, 4.83)),
    ("acrobot", 1, (-83.60, 18.82), (-70.90, 0.70), (-78.50, 9.80)),
    ("acrobot", 4, (-87.39, 33.99), (-80.80, 33.79), (-81.60, 14.91)),
    ("acrobot", 7, (-76.02, 11.38), (-75.70, 13.16), (-77.00, 16.19)),
    ("acrobot", 10, (-85.26, 33.17), (-69.50, 3.98), (-75.90, 12.03)),
    ("hopper", 1, (-0.02, 0.34), (5939.63, 2567.72), (7091.54, 4.43)),
    ("hopper", 4, (42.20, 2.14), (7076.64, 7.21), (7051.52, 12.98)),
    ("hopper", 10, (329.95, 43.55), (7086.81, 5.40), (6951.40, 19.22)),
    ("hopper", 25, (702.33, 16.46), (7249.78, 5.36), (7052.91, 1.17)),
    ("hopper", 50, (6296.17, 17.00), (7027.15, 5.26), (7092.33, 1.83)),
    ("walker", 1, (4.03, 4.18), (354.67, 35.16), (8032.39, 1939.86)),
    ("walker", 4, (327.36, 4.10), (2043.18, 1086.51), (7871.23, 42.50)),
    ("walker", 10, (1187.28, 119.40), (8399.34, 15.87), (7454.98, 2441.02)),
    ("walker", 25, (1347.15, 484.91), (8432.00, 54.68), (8457.88, 52.53)),
    ("walker", 50, (2934.55, 945.70), (8410.72, 63.66), (9199.59, 97.23)),
    ("halfcheetah", 1, (1220.38, 1212.46), (-6647.73, 500.73), (6622.88, 172.69)),
    ("halfcheetah", 4, (-2346.06, 0.09), (4178.90, 325.69), (7138.54, 217.60)),
    ("halfcheetah", 10, (-1813.94, 1.73), (6513.05, 475.13), (7494.07, 189.64)),
    ("halfcheetah", 25, (-1315.82, 22.05), (8538.20, 255.30), (8417.88, 2561.95)),
    ("halfcheetah", 50, (9118.27, 143.82), (8660.19, 380.25), (8567.99, 2982.91)),
    ("ant", 1, (1916.23, 1.86), (1354.49, 1398.33), (8551.13, 296.60)),
    ("ant", 4, (71.39, 260.20), (6382.30, 2714.80), (6825.33, 2194.04)),
    ("ant", 10, (4494.25, 524.08), (6003.85, 3156.21), (8612.25, 161.19)),
    ("ant", 25, (8588.86, 85.31), (7689.52, 2568.24), (8709.75, 162.92)),
    ("ant", 50, (9149.67, 62.40), (8332.24, 1487.32), (7672.79, 2869.48)),
    ("humanoid", 1, (155.16, 14.79), (597.32, 233.80), (8625.99, 4091.31)),
    ("humanoid", 4, (295.51, 39.02), (957.80, 327.40), (10834.24, 31.45)),
    ("humanoid", 10, (313.15, 95.03), (9293.30, 1576.69), (9706.73, 3004.75)),
    ("humanoid", 25, (357.84, 134.90), (8754.26, 2968.61), (10205.11, 718.40)),
    ("humanoid", 50, (388.05, 156.50), (6456.35, 4170.96), (7363.81, 2943.62)),
    ("humanoid", 80, (531.73, 201.71), (2579.94, 1045.17), (9208.88, 2944.76)),
    ("humanoid", 100, (543.90, 154.29), (4814.52, 4092.85), (10222.15, 135.78)),
)
FULLEXP = _table(_FULLEXP_ROWS, ("bc", "gail", "wail"))

# Table tbl:fullexp_reacher ("Experiment results on Reacher-v2"), row by row as typeset:
# dataset size, BC, GAIL, WAIL, GAIL with lambda = 0.001 (each mean, std).
_FULLEXP_REACHER_ROWS = (
    ("reacher", 1, (-559.91, 68.47), (-198916.81, 177278.54), (-489.25, 153.27),
     (-382769.66, 371866.05)),
    ("reacher", 4, (-463.15, 27.30), (-77809.13, 54919.16), (-361.42, 100.12),
     (-10458.54, 2768.60)),
    ("reacher", 10, (-535.07, 45.80), (-27978.31, 17410.60), (-491.86, 120.21),
     (-6516.11, 5052.92)),
    ("reacher", 25, (-561.73, 129.18), (-2065.02, 1172.93), (-426.11, 93.96),
     (-8635.25, 12574.90)),
    ("reacher", 50, (-476.51, 30.87), (-5838.25, 4041.17), (-581.27, 134.10),
     (-4884.68, 661.20)),
    ("reacher", 80, (-386.03, 39.01), (-591.78, 98.99), (-507.84, 98.63),
     (-3321.55, 1066.91)),
    ("reacher", 100, (-469.58, 29.84), (-459.73, 257.68), (-695.68, 121.63),
     (-2717.09, 244.47)),
)
FULLEXP_REACHER = _table(_FULLEXP_REACHER_ROWS, ("bc", "gail", "wail", "gail_entropy"))


def _cells(task: str) -> dict[int, dict[str, Return]]:
    if task == "reacher":
        return FULLEXP_REACHER["reacher"]
    if task not in FULLEXP:
        raise KeyError(f"unknown task {task!r}; the paper's are {TASKS}")
    return FULLEXP[task]


def paper_demo_counts(task: str) -> tuple[int, ...]:
    """The dataset sizes (numbers of expert trajectories) the paper reports for ``task``."""
    return tuple(sorted(_cells(task)))


def paper_methods(task: str) -> tuple[str, ...]:
    """The methods the paper reports for ``task`` (``gail_entropy`` on Reacher only)."""
    return tuple(m for m in METHODS if m in next(iter(_cells(task).values())))


def paper_return(task: str, method: str, demos: int) -> Return:
    """The paper's return (mean ± std over 50 trajectories) of ``method`` on ``task`` with
    ``demos`` trajectories (Table ``tbl:fullexp``; Reacher: ``tbl:fullexp_reacher``)."""
    cells = _cells(task)
    if demos not in cells:
        raise KeyError(f"the paper has no {task} result with {demos} demos "
                       f"(it has {paper_demo_counts(task)})")
    if method not in cells[demos]:
        raise KeyError(f"the paper has no {method!r} result on {task} "
                       f"(it has {paper_methods(task)})")
    return cells[demos][method]


def normalized(ret: float, expert: float, random: float) -> float:
    r"""The normalised score :math:`(R - R_{\text{random}}) / (R_{\text{expert}} -
    R_{\text{random}})`: 1 at the expert's return, 0 at the random policy's (paper Sec. 5)."""
    if expert == random:
        raise ValueError(f"expert and random returns are equal ({expert}): no scale")
    return (ret - random) / (expert - random)


def paper_normalized(task: str, method: str, demos: int) -> Return:
    r"""The paper's return of :func:`paper_return` on the paper's own scale: mean through
    :func:`normalized` with Table ``tbl:trpo_environment``'s expert and random means, and the
    std divided by :math:`R_{\text{expert}} - R_{\text{random}}` (still a std over the paper's
    50 evaluation trajectories, not over seeds)."""
    r, ref = paper_return(task, method, demos), REFERENCES[task]
    span = ref.expert.mean - ref.random.mean
    return Return(normalized(r.mean, ref.expert.mean, ref.random.mean), r.std / abs(span))


def paper_budget(task: str, method: str) -> int:
    r"""Environment steps per run in the paper: 0 for BC; otherwise TRPO batch size
    (Table ``tbl:trpo_parameters``) times the iterations: WAIL's from Table
    ``tbl:wail_parameters`` (Appendix C: "the same amount of environment interactions as ...
    the TRPO policies for experts, however the task Ant requires more iterations": 1500 there
    against 500), GAIL's the experts' TRPO iterations (Sec. 5: "the parameters and environment
    interactions of the TRPO steps are the same as for the training of the expert policies").
    The paper does not state GAIL's Ant budget separately; this reads it as the experts' 25M."""
    if method == "bc":
        return 0
    trpo = TRPO_PARAMETERS[task]
    if method == "wail":
        return trpo.batch_size * WAIL_PARAMETERS[task].iterations
    if method in ("gail", "gail_entropy"):
        return trpo.batch_size * trpo.iterations
    raise KeyError(f"unknown method {method!r}; expected one of {METHODS}")
