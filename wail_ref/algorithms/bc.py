r"""Behavioural cloning: maximum likelihood of the expert's actions, tabular.

For a tabular policy the log-likelihood :math:`\sum_{i,t}\log\pi(a^i_t\mid s^i_t)` is
maximised state by state by the empirical action frequencies. With additive (Dirichlet /
Laplace) smoothing :math:`\kappa \ge 0`,

.. math::

    \pi_{\mathrm{BC}}(a\mid s) = \frac{n(s,a) + \kappa}{n(s) + \kappa A},
    \qquad \pi_{\mathrm{BC}}(a\mid s) = \frac1A \ \text{ if } n(s) = 0,

where :math:`n(s,a)` counts the demonstrated pairs (every step counts once, undiscounted, as
in the likelihood). States the expert never visited get the uniform policy, the maximum-entropy
choice and the :math:`\kappa\to 0^+` limit; this is where BC cannot recover (its compounding
error, Ross & Bagnell 2010). Given an (S, A) occupancy measure instead of trajectories, the
counts are its entries (the infinite-data limit :math:`\pi_{\rho_E}`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wail_ref._validation import check_positive
from wail_ref.algorithms._common import LearnerResult, Timer, check_fit_args
from wail_ref.mdp import FiniteMDP
from wail_ref.occupancy import Trajectories, visit_frequencies

__all__ = ["BC"]


@dataclass(frozen=True)
class BC:
    r"""Behavioural cloning with additive smoothing ``smoothing`` :math:`=\kappa \ge 0`."""

    smoothing: float = 0.0
    name: str = "BC"

    def fit(
        self, mdp: FiniteMDP, demonstrations: Trajectories | np.ndarray, seed: int = 0
    ) -> LearnerResult:
        r"""Empirical (smoothed) action frequencies; no environment interaction, no model.

        Returns
        -------
        LearnerResult(policy (S, A), reward None, info) with ``wall_time_s``,
        ``env_samples = 0``, ``iterations = 0``, ``uses_model = False``, ``unseen_states``
        (number of states with no demonstrated action).
        """
        timer = Timer()
        mdp, demos, _ = check_fit_args(mdp, demonstrations, seed)
        kappa = check_positive(self.smoothing, "smoothing", allow_zero=True)
        S, A = mdp.n_states, mdp.n_actions
        if isinstance(demos, Trajectories):
            counts = (
                visit_frequencies(demos.states[:, :-1], demos.actions, S, A) * demos.actions.size
            )
        else:
            counts = np.asarray(demos, dtype=float)
        n_s = counts.sum(axis=1, keepdims=True)
        denom = n_s + kappa * A
        with np.errstate(invalid="ignore", divide="ignore"):
            policy = np.where(denom > 0, (counts + kappa) / np.where(denom > 0, denom, 1), 1.0 / A)
        info = {
            "wall_time_s": timer.elapsed(),
            "env_samples": 0,
            "iterations": 0,
            "uses_model": False,
            "unseen_states": int((n_s.ravel() == 0).sum()),
        }
        return LearnerResult(policy, None, info)
