"""Shared hypothesis strategies: random valid finite MDPs, policies, rewards, measures.

One RNG is shared per example (``st.shared(st.builds(np.random.default_rng), key="rng")``, the
pattern of imitation's ``test_bc.py``) so that strategies drawn together are reproducible.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from wail_ref import FiniteMDP

rngs = st.shared(st.builds(np.random.default_rng, st.integers(0, 2**32 - 1)), key="rng")
seeds = st.integers(0, 2**32 - 1)
gammas = st.sampled_from([0.5, 0.8, 0.9, 0.95])


def random_stochastic(rng: np.random.Generator, shape: tuple[int, ...], sparsity: float = 0.0):
    """Rows over the last axis are random distributions (Dirichlet(1)), with optional zeros."""
    x = rng.dirichlet(np.ones(shape[-1]), size=shape[:-1])
    if sparsity > 0:
        mask = rng.uniform(size=x.shape) < sparsity
        # keep at least the largest entry in each row
        keep = x == x.max(axis=-1, keepdims=True)
        x = np.where(mask & ~keep, 0.0, x)
        x = x / x.sum(axis=-1, keepdims=True)
    return x


@st.composite
def mdps(
    draw,
    min_states: int = 1,
    max_states: int = 6,
    min_actions: int = 1,
    max_actions: int = 4,
    positive_mu0: bool = True,
    with_features: bool = True,
):
    """A random valid FiniteMDP with reward and [s, a] features."""
    rng = draw(rngs)
    S = draw(st.integers(min_states, max_states))
    A = draw(st.integers(min_actions, max_actions))
    gamma = draw(gammas)
    sparsity = draw(st.sampled_from([0.0, 0.5]))
    P = random_stochastic(rng, (S, A, S), sparsity)
    if positive_mu0:
        mu0 = rng.dirichlet(np.ones(S))
        mu0 = 0.5 * mu0 + 0.5 / S  # bounded away from 0, as the paper assumes
    else:
        mu0 = random_stochastic(rng, (S,), 0.5)
    kwargs = {}
    if with_features:
        kwargs = {
            "state_features": rng.normal(size=(S, 2)),
            "action_features": np.eye(A),
        }
    return FiniteMDP(P, mu0, gamma, reward=rng.normal(size=(S, A)), **kwargs)


@st.composite
def mdp_and_policy(draw, deterministic: bool = False, **mdp_kwargs):
    """(mdp, policy) with a random stochastic (or deterministic) policy."""
    mdp = draw(mdps(**mdp_kwargs))
    rng = draw(rngs)
    S, A = mdp.n_states, mdp.n_actions
    if deterministic:
        pi = np.zeros((S, A))
        pi[np.arange(S), rng.integers(0, A, size=S)] = 1.0
    else:
        pi = random_stochastic(rng, (S, A), draw(st.sampled_from([0.0, 0.5])))
    return mdp, pi


def random_policy(rng: np.random.Generator, S: int, A: int) -> np.ndarray:
    """A random stochastic policy (S, A)."""
    return random_stochastic(rng, (S, A))
