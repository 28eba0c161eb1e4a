r"""A gymnasium environment over any finite MDP of :mod:`wail_ref`, so that the neural code runs
on a problem whose exact answer is known.

:class:`FiniteMDPEnv` turns a :class:`wail_ref.FiniteMDP` into a gymnasium task: observation
the one-hot vector :math:`e_s \in \{0, 1\}^S` (a ``Box``), action an index in ``Discrete(A)``,
:math:`s_0 \sim \mu_0`, :math:`s_{t+1} \sim p(\cdot\mid s_t, a_t)`, reward ``mdp.reward[s, a]``
(monitoring only: imitation never learns from it).

**Discounting (how the sampled occupancy equals** :func:`wail_ref.occupancy_measure` **).** After
each step the episode is cut with probability :math:`1-\gamma` (``geometric_cut=True``). An
episode then lasts :math:`T \sim \mathrm{Geom}(1-\gamma)` steps with :math:`P(T > t) =
\gamma^t`, so the expected number of visits of :math:`(s, a)` in one episode is
:math:`\sum_t \gamma^t P[S_t = s, A_t = a] = \rho_\pi(s, a)/(1-\gamma)` and the pooled,
*unweighted* step frequencies of whole episodes converge to the normalised discounted
occupancy :math:`\rho_\pi`. With the vector env's autoreset the stream of steps is exactly the
paper's restart chain :math:`M_\pi` (restart at :math:`\mu_0` with probability
:math:`1-\gamma`), whose stationary law is :math:`\rho_\pi`
(:func:`wail_ref.sample_restart_chain`); the error of a batch of :math:`n` steps falls like
:math:`n^{-1/2}` (``benchmarks/bench_finite_mdp.py``, section "environment"). The same
argument makes the undiscounted return of an episode an unbiased estimate of the discounted
return :math:`\langle r, \rho_\pi\rangle/(1-\gamma)`.

**The cut is a truncation, not a termination** (``cut_signal="truncated"``, the default). The
MDP itself never terminates; the cut only resamples the start. Reported as ``truncated``, the
learner bootstraps :math:`V(s_{t+1})` with its own :math:`\gamma` (GAE), which estimates the
infinite-horizon discounted value, and :mod:`continuous.rewards` adds no absorbing samples
(those are for terminated episodes, weight :math:`H - T`). Reported as ``terminated``
(``cut_signal="terminated"``, kept for the measurement) it would (i) move occupancy mass
:math:`\propto H - T` onto the absorbing state, far from :math:`\rho_\pi`, and (ii) discount
twice, :math:`\gamma` from the cut and :math:`\gamma` in GAE. With ``geometric_cut=False`` the
episode only ends at the time limit :math:`H`: the steps are then distributed as the
undiscounted average of the first :math:`H` state-action laws, which is not :math:`\rho_\pi`
for any :math:`H` (measured in the same benchmark). The time limit (``max_episode_steps``,
default :func:`default_time_limit`, :math:`\gamma^H \le 10^{-8}`) is a truncation too.

Use the learner's discount equal to ``mdp.gamma`` (``TrainConfig.gamma``; the learners of
:mod:`continuous.learners` do it). The ground cost the neural code uses on these features
without standardisation, :math:`\lVert [e_s, e_a] - [e_{s'}, e_{a'}]\rVert_2 = \sqrt{2[s\ne
s'] + 2[a \ne a']}`, is :func:`onehot_cost` (:func:`wail_ref.euclidean_cost` of
:func:`onehot_mdp`'s ``sa_features()``): the tabular code uses the same metric.

**Registration.** :func:`register_finite_mdp` registers any MDP under a gymnasium id (derived
from a digest of the MDP unless given), so that ``gym.make``, :class:`continuous.rl.rollout.Sampler`
and :class:`continuous.trainer.Trainer` take it like any task. One MDP ships with data:
``wail_ref/FiniteGarnet-v0`` (short name ``finite-garnet``, :func:`finite_garnet_mdp`), whose
expert is the exact soft-optimal policy (:func:`finite_garnet_expert`), with demonstrations,
``expert_policy.pt`` and ``stats.json`` in ``continuous/data/finite-garnet/``
(``python -m continuous.finite_env`` rewrites them).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch

from continuous._io import CLIParser, atomic_torch_save, atomic_write_json
from continuous.demos.dataset import Demonstrations, save_demos
from continuous.demos.files import DATA_DIR
from continuous.envs import env_spec
from continuous.networks import CategoricalPolicy
from continuous.rewards import OccupancySamples
from continuous.rl.rollout import evaluate
from wail_ref import FiniteMDP, expected_return, garnet, soft_value_iteration
from wail_ref.costs import euclidean_cost
from wail_ref.occupancy import occupancy_measure

#: The shipped finite task: a Garnet MDP with one-hot features.
FINITE_GARNET_ID = "wail_ref/FiniteGarnet-v0"
#: Its generator arguments (``wail_ref.garnet``) and the expert's temperature.
FINITE_GARNET = {"n_states": 10, "n_actions": 3, "branching": 3, "gamma": 0.9, "seed": 0}
FINITE_GARNET_EXPERT_TEMPERATURE = 0.05
CUT_SIGNALS = ("truncated", "terminated")


def default_time_limit(gamma: float, tail: float = 1e-8) -> int:
    r"""Smallest :math:`H` with :math:`\gamma^H \le` ``tail``: the time limit at which the
    geometric cut has ended all but a fraction ``tail`` of the episodes (175 for 0.9)."""
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"gamma: must lie in (0, 1), got {gamma}")
    return max(1, math.ceil(math.log(tail) / math.log(gamma)))


def onehot_mdp(mdp: FiniteMDP) -> FiniteMDP:
    """``mdp`` with one-hot state and action features (``sa_features()`` = :math:`[e_s, e_a]`),
    the features :class:`FiniteMDPEnv` exposes to the neural code."""
    if not isinstance(mdp, FiniteMDP):
        raise ValueError(f"mdp: expected a wail_ref.FiniteMDP, got {type(mdp).__name__}")
    return FiniteMDP(mdp.P, mdp.mu0, mdp.gamma, mdp.reward, np.eye(mdp.n_states),
                     np.eye(mdp.n_actions), mdp.name)


def onehot_cost(mdp: FiniteMDP) -> np.ndarray:
    r"""(n, n) ground cost :math:`\sqrt{2[s\ne s'] + 2[a\ne a']}` over flat indices ``s * A + a``:
    the Euclidean cost of :math:`[e_s, e_a]`, which :mod:`continuous.rewards` computes on these
    features when ``standardize=False``."""
    return euclidean_cost(onehot_mdp(mdp).sa_features())


def mdp_digest(mdp: FiniteMDP) -> str:
    """A short hex digest of the MDP's dynamics, start law, discount and reward."""
    h = hashlib.sha1()
    T = mdp.transition_matrix
    for arr in (T.data, T.indices, T.indptr, np.asarray(mdp.mu0)):
        h.update(np.ascontiguousarray(arr).tobytes())
    h.update(repr((mdp.n_states, mdp.n_actions, float(mdp.gamma))).encode())
    if mdp.reward is not None:
        h.update(np.ascontiguousarray(mdp.reward).tobytes())
    return h.hexdigest()[:10]


class FiniteMDPEnv(gym.Env):
    r"""A :class:`wail_ref.FiniteMDP` as a gymnasium environment (module docstring).

    Parameters
    ----------
    mdp : FiniteMDP (S states, A actions).
    geometric_cut : cut the episode with probability :math:`1-\gamma` after each step (so that
        step frequencies estimate :math:`\rho_\pi`); False: only the time limit ends it.
    cut_signal : ``"truncated"`` (default; the MDP does not terminate) or ``"terminated"``
        (only for measuring what goes wrong).

    The current state index is ``self.state`` (what :class:`continuous.rl.rollout.Sampler` saves
    for an exact resume); all randomness comes from ``self.np_random``.
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, mdp: FiniteMDP, geometric_cut: bool = True, cut_signal: str = "truncated"):
        if not isinstance(mdp, FiniteMDP):
            raise ValueError(f"mdp: expected a wail_ref.FiniteMDP, got {type(mdp).__name__}")
        if cut_signal not in CUT_SIGNALS:
            raise ValueError(f"cut_signal: expected one of {CUT_SIGNALS}, got {cut_signal!r}")
        self.mdp = mdp
        self.geometric_cut = bool(geometric_cut)
        self.cut_signal = cut_signal
        S, A = mdp.n_states, mdp.n_actions
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(S,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(A)
        T = mdp.transition_matrix
        self._indptr, self._indices = T.indptr, T.indices
        self._cum = np.cumsum(T.data)  # global running sum: row k's CDF is a slice of it
        self._mu_cdf = np.cumsum(np.asarray(mdp.mu0, dtype=np.float64))
        self._reward = (np.zeros((S, A)) if mdp.reward is None
                        else np.asarray(mdp.reward, dtype=np.float64))
        self._eye = np.eye(S, dtype=np.float32)
        self.state: int | None = None

    def _obs(self, s: int) -> np.ndarray:
        return self._eye[s].copy()

    def _next_state(self, row: int) -> int:
        lo, hi = self._indptr[row], self._indptr[row + 1]
        base = self._cum[lo - 1] if lo > 0 else 0.0
        u = base + self.np_random.random() * (self._cum[hi - 1] - base)
        k = min(int(np.searchsorted(self._cum[lo:hi], u, side="right")) + lo, hi - 1)
        return int(self._indices[k])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Draw :math:`s_0 \\sim \\mu_0`; returns ``(e_{s_0}, {})``."""
        super().reset(seed=seed)
        u = self.np_random.random() * self._mu_cdf[-1]
        self.state = min(int(np.searchsorted(self._mu_cdf, u, side="right")),
                         self.mdp.n_states - 1)
        return self._obs(self.state), {}

    def step(self, action):
        """One transition; the geometric cut is reported as ``cut_signal`` (module docstring)."""
        if self.state is None:
            raise RuntimeError("step() before reset()")
        a = int(action)
        if not 0 <= a < self.mdp.n_actions:
            raise ValueError(f"action: expected an index in [0, {self.mdp.n_actions}), got {action!r}")
        s = self.state
        r = float(self._reward[s, a])
        self.state = self._next_state(s * self.mdp.n_actions + a)
        cut = self.geometric_cut and self.np_random.random() >= self.mdp.gamma
        terminated = cut and self.cut_signal == "terminated"
        truncated = cut and self.cut_signal == "truncated"
        return self._obs(self.state), r, terminated, truncated, {}


def register_finite_mdp(
    mdp: FiniteMDP,
    env_id: str | None = None,
    *,
    geometric_cut: bool = True,
    cut_signal: str = "truncated",
    max_episode_steps: int | None = None,
) -> str:
    """Register ``mdp`` with gymnasium and return its id.

    Parameters
    ----------
    mdp : FiniteMDP.
    env_id : the id to use; default ``wail_ref/FiniteMDP-<digest>-v0`` (same MDP and options,
        same id, registered once).
    geometric_cut, cut_signal : as :class:`FiniteMDPEnv`.
    max_episode_steps : time limit H (default :func:`default_time_limit` of ``mdp.gamma``).
    """
    if not isinstance(mdp, FiniteMDP):
        raise ValueError(f"mdp: expected a wail_ref.FiniteMDP, got {type(mdp).__name__}")
    H = default_time_limit(mdp.gamma) if max_episode_steps is None else int(max_episode_steps)
    if H < 1:
        raise ValueError(f"max_episode_steps: must be >= 1, got {max_episode_steps}")
    kwargs = {"mdp": mdp, "geometric_cut": bool(geometric_cut), "cut_signal": cut_signal}
    if env_id is None:
        tag = "" if (geometric_cut, cut_signal) == (True, "truncated") else (
            f"-{'g' if geometric_cut else 'n'}{cut_signal[:4]}")
        env_id = f"wail_ref/FiniteMDP-{mdp_digest(mdp)}{tag}-H{H}-v0"
    if env_id in gym.registry:
        spec = gym.registry[env_id]
        old = spec.kwargs.get("mdp")
        if (isinstance(old, FiniteMDP) and mdp_digest(old) == mdp_digest(mdp)
                and spec.max_episode_steps == H
                and all(spec.kwargs.get(k) == v for k, v in kwargs.items() if k != "mdp")):
            return env_id
        del gym.registry[env_id]  # re-register under the same id with the new MDP
    gym.register(env_id, entry_point=FiniteMDPEnv, kwargs=kwargs, max_episode_steps=H)
    return env_id


def finite_mdp_of(env_id: str) -> FiniteMDP | None:
    """The :class:`wail_ref.FiniteMDP` behind a registered id (None for other tasks)."""
    env = gym.make(env_id)
    try:
        base = env.unwrapped
        return base.mdp if isinstance(base, FiniteMDPEnv) else None
    finally:
        env.close()


def env_id_for(mdp: FiniteMDP, prefer: str | None = None) -> str:
    """The id under which ``mdp`` runs: ``prefer`` if it is registered with the same MDP (e.g.
    the ``env_id`` of demonstrations), else :func:`register_finite_mdp`'s."""
    if prefer is not None and prefer in gym.registry:
        other = finite_mdp_of(prefer)
        if other is not None and mdp_digest(other) == mdp_digest(mdp):
            return prefer
    return register_finite_mdp(mdp)


# ------------------------------------------------------------------------ the shipped task


def finite_garnet_mdp() -> FiniteMDP:
    """The MDP of ``wail_ref/FiniteGarnet-v0``: ``wail_ref.garnet(**FINITE_GARNET)`` with
    one-hot features (the Garnet's random state features replaced)."""
    m = garnet(**FINITE_GARNET)
    return FiniteMDP(m.P, m.mu0, m.gamma, m.reward, np.eye(m.n_states), np.eye(m.n_actions),
                     name="finite-garnet")


def finite_garnet_env(**kwargs) -> FiniteMDPEnv:
    """Entry point of ``wail_ref/FiniteGarnet-v0`` (registered in :mod:`continuous.envs`)."""
    return FiniteMDPEnv(finite_garnet_mdp(), **kwargs)


def finite_garnet_expert() -> np.ndarray:
    r"""The shipped expert: the soft-optimal policy of the true reward at temperature
    :data:`FINITE_GARNET_EXPERT_TEMPERATURE` (``wail_ref.soft_value_iteration``), (S, A)."""
    mdp = finite_garnet_mdp()
    return soft_value_iteration(mdp, mdp.reward, FINITE_GARNET_EXPERT_TEMPERATURE).policy


# ------------------------------------------------------------------------ policies and data


def exact_policy_network(policy: np.ndarray, hidden: tuple[int, int] = (100, 100)):
    r"""A :class:`continuous.networks.CategoricalPolicy` that computes the table ``policy``
    exactly on one-hot observations (up to float32 rounding).

    With the identity normaliser, layer 1 maps :math:`e_s \mapsto \tanh(1)\,e_s`, layer 2 to
    :math:`t\,e_s` with :math:`t = \tanh(\tanh 1)`, and the output layer's column s is
    :math:`\log\pi(\cdot\mid s)/t` (log 0 replaced by -60). Needs :math:`S \le` the hidden width.
    """
    pi = np.asarray(policy, dtype=np.float64)
    if pi.ndim != 2 or np.any(pi < 0) or np.any(np.abs(pi.sum(axis=1) - 1.0) > 1e-6):
        raise ValueError(f"policy: expected an (S, A) array with rows summing to 1, got {pi.shape}")
    S, A = pi.shape
    if S > min(hidden):
        raise ValueError(f"policy: {S} states do not fit the hidden width {min(hidden)}")
    net = CategoricalPolicy(S, A, hidden)
    net.normalizer.set_stats(np.zeros(S), np.ones(S), 1.0)
    with np.errstate(divide="ignore"):
        logits = np.maximum(np.log(pi), -60.0)
    logits = logits - logits.max(axis=1, keepdims=True)
    l1, l2, l3 = net.logits_net[0], net.logits_net[2], net.logits_net[4]
    with torch.no_grad():
        for layer in (l1, l2, l3):
            layer.weight.zero_()
            layer.bias.zero_()
        idx = torch.arange(S)
        l1.weight[idx, idx] = 1.0
        l2.weight[idx, idx] = 1.0
        z = 1.0 / math.sqrt(1.0 + 1e-8)  # the normaliser's (1 - 0) / sqrt(1 + 1e-8)
        t = math.tanh(math.tanh(z))
        l3.weight[:, :S] = torch.as_tensor(logits.T / t, dtype=torch.float32)
    return net


def policy_table(policy: torch.nn.Module, n_states: int) -> np.ndarray:
    """(S, A) action probabilities of a categorical policy network at every one-hot state."""
    with torch.no_grad():
        logits = policy.dist(torch.eye(n_states)).logits.double()
        return torch.softmax(logits, dim=-1).numpy()  # float64: rows sum to 1 to ~1e-16


def sample_demonstrations(
    env_id: str, policy: np.ndarray, n_trajectories: int, seed: int = 0
) -> Demonstrations:
    """Record ``n_trajectories`` episodes (geometric length) of the stochastic table ``policy``
    in the registered finite env ``env_id``; episode k is seeded with ``seed + k``.

    Returns :class:`continuous.demos.dataset.Demonstrations` (one-hot observations, integer actions,
    ``terminated`` all False). Their unweighted step frequencies estimate :math:`\\rho_\\pi`
    (:func:`demonstrations_occupancy`).
    """
    spec = env_spec(env_id)
    net = exact_policy_network(policy)
    return Demonstrations.from_policy(net, spec, int(n_trajectories), seed=seed,
                                      deterministic=False)


def demonstrations_occupancy(demos: Demonstrations, n_states: int, n_actions: int) -> np.ndarray:
    r"""(S, A) unweighted step frequencies of finite-env demonstrations: the expert measure
    :math:`\hat\rho_E` the neural reward step samples from (:func:`continuous.rewards.demo_samples`
    gives every step weight 1), to hand to the tabular side."""
    obs = np.asarray(demos.observations)
    if obs.shape[1] != n_states:
        raise ValueError(f"demos: observations have {obs.shape[1]} columns, expected {n_states}")
    s = obs.argmax(axis=1)
    counts = np.bincount(s * n_actions + np.asarray(demos.actions), minlength=n_states * n_actions)
    return (counts / counts.sum()).reshape(n_states, n_actions)


def occupancy_samples(rho: np.ndarray):
    r""":class:`continuous.rewards.OccupancySamples` of all S·A one-hot pairs with weights
    ``rho`` (flat order ``s * A + a``): an exact measure in the neural code's format."""
    r = np.asarray(rho, dtype=np.float64)
    if r.ndim != 2 or np.any(r < 0) or abs(r.sum() - 1.0) > 1e-8:
        raise ValueError("rho: expected an (S, A) probability array")
    S, A = r.shape
    feat = torch.cat([torch.eye(S).repeat_interleave(A, 0), torch.eye(A).repeat(S, 1)], 1)
    return OccupancySamples(feat, torch.zeros(S * A, dtype=torch.bool),
                            torch.as_tensor(r.ravel() / r.sum()))


def samples_occupancy(samples, n_states: int, n_actions: int) -> tuple[np.ndarray, float]:
    """Read an :class:`continuous.rewards.OccupancySamples` over one-hot features back as a
    measure: ``(rho (S, A) of the real samples, mass of the absorbing samples)``; together they
    sum to 1."""
    real = ~samples.absorbing
    f = samples.features[real].numpy()
    w = samples.weights[real].numpy()
    s, a = f[:, :n_states].argmax(1), f[:, n_states:n_states + n_actions].argmax(1)
    rho = np.bincount(s * n_actions + a, weights=w, minlength=n_states * n_actions)
    return rho.reshape(n_states, n_actions), float(samples.weights[samples.absorbing].sum())


# ------------------------------------------------------------------------ shipped data


def export_finite_garnet(n_demos: int = 20, seed: int = 0, out_dir: str | Path | None = None,
                         log=print) -> dict:
    """Write ``demos.npz``, ``expert_policy.pt`` and ``stats.json`` of ``finite-garnet``."""
    out = Path(out_dir) if out_dir is not None else DATA_DIR / "finite-garnet"
    out.mkdir(parents=True, exist_ok=True)
    mdp, pi = finite_garnet_mdp(), finite_garnet_expert()
    spec = env_spec(FINITE_GARNET_ID)
    net = exact_policy_network(pi)
    demos = sample_demonstrations(FINITE_GARNET_ID, pi, n_demos, seed=seed)
    save_demos(demos, out / "demos.npz")
    atomic_torch_save({"state_dict": net.state_dict(), "env_id": FINITE_GARNET_ID,
                       "hidden": [100, 100], "discrete": True, "policy_table": pi},
                      out / "expert_policy.pt")
    # 1000 episodes: a geometric episode's return has a standard deviation close to its mean
    ev = evaluate(net, spec, 1000, seed=1_000_000, deterministic=False)
    ev_det = evaluate(net, spec, 1000, seed=1_000_000, deterministic=True)
    ev_rand = evaluate(None, spec, 1000, seed=2_000_000)
    uniform = np.full_like(pi, 1.0 / mdp.n_actions)
    rho_hat = demonstrations_occupancy(demos, mdp.n_states, mdp.n_actions)
    stats = {
        "env_id": FINITE_GARNET_ID,
        "scripted": False,
        "exact": True,
        "how": (f"exact soft-optimal policy of the true reward, wail_ref.soft_value_iteration at "
                f"temperature {FINITE_GARNET_EXPERT_TEMPERATURE} (no training)"),
        "command": "python -m continuous.finite_env",
        "mdp": {**FINITE_GARNET, "features": "one-hot", "time_limit": spec.max_episode_steps,
                "episode_end": "cut with probability 1 - gamma after each step (truncation)"},
        "seed": seed,
        "expert_temperature": FINITE_GARNET_EXPERT_TEMPERATURE,
        "expert_return": {"mean": ev.mean, "std": ev.std, "n_episodes": len(ev.returns),
                          "mean_length": float(np.mean(ev.lengths)), "deterministic": False},
        "expert_return_deterministic": {"mean": ev_det.mean, "std": ev_det.std,
                                        "mean_length": float(np.mean(ev_det.lengths))},
        "expert_return_exact": expected_return(mdp, pi),
        "random_return": {"mean": ev_rand.mean, "std": ev_rand.std,
                          "n_episodes": len(ev_rand.returns), "policy": "uniform random actions"},
        "random_return_exact": expected_return(mdp, uniform),
        "demos": {"file": "demos.npz", "n_trajectories": demos.n_trajectories,
                  "n_steps": int(demos.observations.shape[0]),
                  "mean_return": float(demos.returns.mean()),
                  "mean_length": float(demos.lengths.mean()), "deterministic": False,
                  "l1_to_exact_occupancy": float(np.abs(rho_hat - occupancy_measure(mdp, pi)).sum())},
        "note": ("episode returns are undiscounted sums over geometric episodes: unbiased "
                 "estimates of the discounted return <r, rho>/(1 - gamma) (the *_exact keys)"),
    }
    atomic_write_json(stats, out / "stats.json")
    log(f"wrote {out}: {demos.n_trajectories} demos ({demos.observations.shape[0]} steps), expert "
        f"return {ev.mean:.3f} (exact {stats['expert_return_exact']:.3f}), random {ev_rand.mean:.3f}")
    return stats


def main(argv=None) -> None:
    p = CLIParser(prog="python -m continuous.finite_env",
                  description="Write the shipped data of finite-garnet.")
    p.add_argument("--demos", type=int, default=20, help="number of demonstrations")
    p.add_argument("--seed", type=int, default=0, help="seed of the first demonstration")
    p.add_argument("--out", default=None, help="output directory (default: shipped data dir)")
    a = p.parse_args(argv)
    print(json.dumps(export_finite_garnet(a.demos, a.seed, a.out, log=lambda *_: None)["demos"]))


if __name__ == "__main__":
    main()
