r"""Maximum causal entropy IRL (Ziebart et al. 2010) with linear features, discounted form.

The reward is linear, :math:`r_\theta(s,a) = \theta^\top\phi(s,a)`, and Eq. (MCEIRL) of the
paper with an entropy weight :math:`\lambda` reads

.. math::

    \max_\theta\; g(\theta) = \langle r_\theta, \hat\rho_E\rangle
    - \max_\pi\big(\langle r_\theta, \rho_\pi\rangle + \lambda H(\pi)\big)
    - \tfrac{\kappa}{2}\lVert\theta\rVert^2
    = \theta^\top\hat\mu_E - (1-\gamma)\,\mu_0^\top V^{\mathrm{soft}}_\theta
    - \tfrac{\kappa}{2}\lVert\theta\rVert^2,

using :math:`(1-\gamma)\mu_0^\top V^{\mathrm{soft}} = \langle r,\rho_\pi\rangle + \lambda H` at
temperature :math:`\alpha = \lambda/(1-\gamma)`. :math:`g` is concave (a minimum of affine
functions of :math:`\theta` minus a square), and by Danskin's theorem

.. math::

    \nabla g(\theta) = \hat\mu_E - \mu_{\pi_\theta} - \kappa\theta, \qquad
    \mu_\pi = \sum_{s,a}\rho_\pi(s,a)\,\phi(s,a),

the expert minus model feature expectations, where :math:`\pi_\theta` is the soft-optimal
policy of :math:`r_\theta` (the soft value iteration inner loop,
:func:`wail_ref.planning.soft_value_iteration`). We maximise :math:`g` with L-BFGS. At
:math:`\kappa = 0` the optimum matches feature expectations, :math:`\mu_{\pi_\theta} =
\hat\mu_E`, when :math:`\hat\mu_E` lies in the interior of the set of achievable ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from wail_ref._validation import as_finite_array, check_int, check_positive
from wail_ref.algorithms._common import LearnerResult, Timer, check_fit_args, expert_occupancy
from wail_ref.mdp import FiniteMDP
from wail_ref.occupancy import Trajectories, occupancy_measure
from wail_ref.planning import soft_value_iteration

__all__ = ["MCEIRL", "mce_features"]


def mce_features(mdp: FiniteMDP, features: str | np.ndarray = "sa") -> np.ndarray:
    r"""Feature matrix :math:`\Phi` (S * A, k): ``"sa"`` = ``mdp.sa_features()`` (the
    coordinates WAIL's ground cost uses), ``"one_hot"`` = identity (tabular reward), or an
    explicit (S * A, k) array."""
    n = mdp.n_state_actions
    if isinstance(features, str):
        if features == "sa":
            return np.asarray(mdp.sa_features(), dtype=float)
        if features == "one_hot":
            return np.eye(n)
        raise ValueError(f"features: expected 'sa', 'one_hot' or an array, got {features!r}")
    phi = as_finite_array(features, "features", ndim=2)
    if phi.shape[0] != n:
        raise ValueError(f"features: expected {n} rows (S * A), got shape {phi.shape}")
    return phi


@dataclass(frozen=True)
class MCEIRL:
    r"""MCE-IRL with linear reward :math:`\theta^\top\phi` (module docstring).

    Attributes
    ----------
    entropy_weight : :math:`\lambda > 0` (1 in the paper's Eq. (MCEIRL), 0.1 here; with a free scale of
        :math:`\theta` it only matters relative to ``l2``).
    features : ``"sa"``, ``"one_hot"`` or an (S * A, k) array.
    l2 : :math:`\kappa \ge 0`, ridge on :math:`\theta` (keeps it finite when
        :math:`\hat\mu_E` is on the boundary, e.g. a deterministic expert).
    max_iter, gtol, ftol : L-BFGS-B limits (scipy's ``maxiter``, ``gtol``, ``ftol``); the run
        stops at whichever binds first, and with the default ``ftol`` (scipy's own, a relative
        decrease of 2.2e-9) that is usually ``ftol``: lower it for a ``gtol``-accurate θ.
        ``info["stop"]`` says which one stopped it.
    max_inner : soft policy-iteration sweeps per evaluation.
    """

    entropy_weight: float = 0.1
    features: str | np.ndarray = "sa"
    l2: float = 1e-2
    max_iter: int = 200
    gtol: float = 1e-8
    ftol: float = 2.220446049250313e-09
    max_inner: int = 1000
    name: str = "MCE-IRL"

    def fit(
        self, mdp: FiniteMDP, demonstrations: Trajectories | np.ndarray, seed: int = 0
    ) -> LearnerResult:
        r"""Maximise :math:`g(\theta)`; returns the soft-optimal policy of :math:`r_\theta`.

        Returns
        -------
        LearnerResult(policy (S, A), reward :math:`\theta^\top\phi` (S, A), info) with
        ``wall_time_s``, ``env_samples = 0``, ``iterations``, ``uses_model = True``,
        ``theta`` (k,), ``feature_gap`` (:math:`\lVert\hat\mu_E - \mu_{\pi_\theta}\rVert_\infty`),
        ``objective`` (:math:`g`).
        """
        timer = Timer()
        mdp, demos, _ = check_fit_args(mdp, demonstrations, seed)
        lam = check_positive(self.entropy_weight, "entropy_weight")
        kappa = check_positive(self.l2, "l2", allow_zero=True)
        check_int(self.max_iter, "max_iter", minimum=1)
        check_positive(self.gtol, "gtol")
        check_positive(self.ftol, "ftol")
        check_int(self.max_inner, "max_inner", minimum=1)
        alpha = lam / (1.0 - mdp.gamma)
        phi = mce_features(mdp, self.features)
        S, A = mdp.n_states, mdp.n_actions
        mu_e = phi.T @ expert_occupancy(mdp, demos).ravel()
        mu0 = np.asarray(mdp.mu0)
        cache: dict = {}

        def neg_g(theta: np.ndarray) -> tuple[float, np.ndarray]:
            r = (phi @ theta).reshape(S, A)
            plan = soft_value_iteration(mdp, r, alpha, tol=1e-9, max_iterations=self.max_inner)
            rho = occupancy_measure(mdp, plan.policy).ravel()
            g = theta @ mu_e - (1 - mdp.gamma) * mu0 @ plan.v - 0.5 * kappa * theta @ theta
            grad = mu_e - phi.T @ rho - kappa * theta
            cache.update(policy=plan.policy, reward=r, gap=float(np.abs(mu_e - phi.T @ rho).max()))
            return -float(g), -grad

        res = minimize(
            neg_g,
            np.zeros(phi.shape[1]),
            jac=True,
            method="L-BFGS-B",
            options={"maxiter": self.max_iter, "gtol": self.gtol, "ftol": self.ftol},
        )
        neg_g(res.x)  # make the cache match the returned theta
        info = {
            "wall_time_s": timer.elapsed(),
            "env_samples": 0,
            "iterations": int(res.nit),
            "uses_model": True,
            "theta": res.x.copy(),
            "feature_gap": cache["gap"],
            "objective": -float(res.fun),
            "stop": str(res.message),
        }
        return LearnerResult(cache["policy"], cache["reward"], info)
