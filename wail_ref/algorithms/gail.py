r"""Tabular GAIL (Ho & Ermon 2016) as the paper describes it (Sec. 2 and Sec. 5).

A tabular discriminator :math:`D(s,a) = \sigma(w_{sa})` (one logit per state-action) is the
probability that :math:`(s,a)` comes from the *policy*. It ascends

.. math::

    \mathcal L(w) = \mathbb E_{\rho_\pi}[\log D(s,a)] + \mathbb E_{\rho_E}[\log(1 - D(s,a))],

whose maximiser for fixed :math:`\pi` is :math:`D^* = \rho_\pi/(\rho_\pi + \rho_E)` pointwise,
equal to :math:`1/2` on the support once :math:`\rho_\pi = \rho_E` (the paper's remark that
the GAIL cost becomes constant). The policy minimises the cost :math:`\log D` plus
:math:`-\lambda H` (entropy optional, ``entropy_weight = 0`` by default as in most of the
paper's runs), i.e. it ascends the reward :math:`\hat r = -\log D` with the same
KL-constrained natural-gradient step as WAIL
(:func:`~wail_ref.algorithms._common.mirror_policy_step`). The two modes mirror
:class:`~wail_ref.algorithms.wail.WAIL`: ``"exact"`` (exact :math:`\rho_\pi`, exact soft
values) and ``"sampled"`` (rollouts, Monte-Carlo Q, expert minibatches). Pairs never sampled
keep the initial logit 0, i.e. :math:`-\log D = \log 2`: a tabular discriminator has no
geometry to generalise with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import expit, log_expit

from wail_ref._validation import check_int, check_positive
from wail_ref.algorithms._common import (
    Adam,
    LearnerResult,
    Timer,
    check_common,
    check_fit_args,
    check_rollout_memory,
    expert_occupancy,
    mirror_policy_step,
    monte_carlo_q,
    rollout,
    uniform_policy,
)
from wail_ref.mdp import FiniteMDP
from wail_ref.occupancy import Trajectories, occupancy_measure
from wail_ref.planning import soft_policy_evaluation

__all__ = ["GAIL", "discriminator_objective"]


def discriminator_objective(
    logits: np.ndarray, policy_weights: np.ndarray, expert_weights: np.ndarray
) -> tuple[float, np.ndarray]:
    r"""GAIL's discriminator objective and its gradient in the logits.

    .. math::

        \mathcal L(w) = \sum_x a_x \log\sigma(w_x) + \sum_x b_x \log(1-\sigma(w_x)),\qquad
        \partial_{w_x}\mathcal L = a_x (1 - \sigma(w_x)) - b_x\,\sigma(w_x).

    Parameters
    ----------
    logits : (n,) array :math:`w`; policy_weights : (n,) :math:`a = \hat\rho_\pi`;
    expert_weights : (n,) :math:`b = \hat\rho_E`.

    Returns
    -------
    (value, gradient (n,)).
    """
    d = expit(logits)
    value = float(policy_weights @ log_expit(logits) + expert_weights @ log_expit(-logits))
    return value, policy_weights * (1.0 - d) - expert_weights * d


@dataclass(frozen=True)
class GAIL:
    r"""Generative adversarial imitation learning with a tabular discriminator.

    Attributes
    ----------
    mode : ``"sampled"`` or ``"exact"`` (as :class:`~wail_ref.algorithms.wail.WAIL`).
    n_iterations : outer iterations.
    entropy_weight : :math:`\lambda \ge 0` (0: no entropy term).
    disc_lr : Adam learning rate of the discriminator logits.
    disc_steps : discriminator steps per iteration.
    step_size, max_kl : natural-gradient policy step and trust region.
    n_rollouts, horizon, expert_batch_size : sampled mode.
    """

    mode: str = "sampled"
    n_iterations: int = 150
    entropy_weight: float = 0.0
    disc_lr: float = 0.1
    disc_steps: int = 5
    step_size: float = 1.0
    max_kl: float | None = 0.1
    n_rollouts: int = 10
    horizon: int = 50
    expert_batch_size: int | None = None
    name: str = "GAIL"

    def _validate(self, gamma: float) -> float:
        alpha = check_common(
            self.n_iterations, self.entropy_weight, self.step_size, gamma, self.mode
        )
        check_positive(self.disc_lr, "disc_lr")
        check_int(self.disc_steps, "disc_steps", minimum=1)
        if self.max_kl is not None:
            check_positive(self.max_kl, "max_kl")
        check_int(self.n_rollouts, "n_rollouts", minimum=1)
        check_int(self.horizon, "horizon", minimum=1)
        if self.expert_batch_size is not None:
            check_int(self.expert_batch_size, "expert_batch_size", minimum=1)
        return alpha

    def fit(
        self, mdp: FiniteMDP, demonstrations: Trajectories | np.ndarray, seed: int = 0
    ) -> LearnerResult:
        r"""Alternate discriminator ascent and policy steps on the cost :math:`\log D`.

        Parameters as :meth:`WAIL.fit <wail_ref.algorithms.wail.WAIL.fit>`.

        Returns
        -------
        LearnerResult(policy (last iterate), reward = :math:`-\log D` (S, A) averaged over the
        second half of the iterations (as :class:`~wail_ref.algorithms.wail.WAIL`), info) with
        info keys ``wall_time_s``, ``env_samples``, ``iterations``, ``uses_model``,
        ``discriminator`` (last :math:`D`, (S, A)), ``disc_objective`` (per iteration),
        ``reward_last`` (last :math:`-\log D`).
        """
        timer = Timer()
        mdp, demos, seed = check_fit_args(mdp, demonstrations, seed)
        alpha = self._validate(mdp.gamma)
        check_rollout_memory("GAIL", self.n_rollouts, self.horizon, mdp, self.mode)
        rng = np.random.default_rng(seed)
        S, A = mdp.n_states, mdp.n_actions
        rho_e = expert_occupancy(mdp, demos).ravel()
        w = np.zeros(S * A)
        opt = Adam(S * A, self.disc_lr)
        pi = uniform_policy(mdp)
        v_crit = np.zeros(S)
        env_samples = 0
        history: list[float] = []
        reward = -log_expit(w).reshape(S, A)
        r_avg = np.zeros((S, A))
        for k in range(self.n_iterations):
            if self.mode == "exact":
                a, batch = occupancy_measure(mdp, pi).ravel(), None
            else:
                batch = rollout(mdp, pi, self.n_rollouts, self.horizon, rng)
                env_samples += batch.n_samples
                a = batch.occupancy.ravel()
            b = rho_e
            if self.mode == "sampled" and self.expert_batch_size is not None:
                b = rng.multinomial(self.expert_batch_size, rho_e) / self.expert_batch_size
            for _ in range(self.disc_steps):
                _, grad = discriminator_objective(w, a, b)
                w = w + opt.ascent_step(grad)
            history.append(discriminator_objective(w, a, b)[0])
            reward = -log_expit(w).reshape(S, A)  # reward = -cost = -log D
            if k >= self.n_iterations // 2:  # ergodic average of the second half, as WAIL
                r_avg += (reward - r_avg) / (k - self.n_iterations // 2 + 1)
            if self.mode == "exact":
                _, q = soft_policy_evaluation(mdp, pi, reward, alpha)
                pi, _ = mirror_policy_step(
                    pi,
                    q,
                    alpha,
                    self.step_size,
                    state_weights=a.reshape(S, A).sum(axis=1),
                    max_kl=self.max_kl,
                )
            else:
                q, mask, v_hat = monte_carlo_q(mdp, batch, reward, pi, alpha, v_crit)
                v_crit = np.where(np.isnan(v_hat), v_crit, v_hat)
                pi, _ = mirror_policy_step(
                    pi,
                    q,
                    alpha,
                    self.step_size,
                    state_weights=batch.occupancy.sum(axis=1),
                    max_kl=self.max_kl,
                    mask=mask,
                )
        info = {
            "wall_time_s": timer.elapsed(),
            "env_samples": int(env_samples),
            "iterations": self.n_iterations,
            "uses_model": self.mode == "exact",
            "discriminator": expit(w).reshape(S, A),
            "disc_objective": history,
            "reward_last": reward,
        }
        return LearnerResult(pi, r_avg, info)
