r"""Tabular WAIL, Algorithm 1 of the paper, in an exact and a sample-based mode.

Each iteration k does the two steps of Algorithm 1.

1. **OT step on the reward** (Eq. (reg_ot)). A tabular reward :math:`r_w \in \mathbb
   R^{S\times A}` (one parameter per state-action) takes ``reward_steps`` Adam ascent steps on

   .. math::

       L(r) = \sum_j b_j\, r(y_j) - \sum_i a_i\, r(x_i)
       + \sum_{ij} a_i b_j\, \Omega_{d,\varepsilon}\big(r(y_j) - r(x_i) - d(x_i, y_j)\big),

   computed by the single shared implementation
   :func:`wail_ref.regularized.ot_dual_objective` (source = policy, target = expert), with the
   Euclidean ground cost :math:`d` on the state-action features ``mdp.sa_features()``
   (:func:`wail_ref.costs.euclidean_cost`), L2 regularisation by default as in the paper.
   ``mode="exact"``: :math:`a = \rho_{\pi_k}` (exact occupancy measure) and :math:`b =
   \hat\rho_E` (discount-weighted empirical occupancy of the demonstrations).
   ``mode="sampled"``: :math:`a` is the discount-weighted empirical occupancy of
   ``n_rollouts`` trajectories of ``horizon`` steps of :math:`\pi_k` (the minibatch :math:`X`,
   duplicates merged into weights), :math:`b` that of the demonstrations or of a minibatch of
   ``expert_batch_size`` expert pairs drawn from it (:math:`Y`).

2. **KL-constrained natural-gradient policy step** on :math:`\hat r - \lambda\log
   \pi_{\text{old}}` (Eq. (policy_gradient)), which for a tabular softmax policy is the
   mirror-descent step :math:`\pi_{k+1}\propto\pi_k^{1-\eta'\alpha} e^{\eta' Q}` derived in
   :mod:`wail_ref.algorithms._common` (:func:`~wail_ref.algorithms._common.mirror_policy_step`),
   :math:`\alpha = \lambda/(1-\gamma)`. Exact mode: :math:`Q` from exact soft policy
   evaluation. Sampled mode: :math:`Q` from Monte-Carlo returns of the same rollouts
   (bootstrapped at the horizon by a tabular critic), only on visited pairs.

**Which reward drives the policy** (``policy_reward``). The paper uses the potential itself,
:math:`\hat r = r_w` (``"potential"``, default). The gradient of the regularised Wasserstein
distance :math:`W_\varepsilon(a) = \max_r L(r; a)` with respect to the policy's measure is,
by Danskin's theorem, :math:`\partial W_\varepsilon/\partial a_i = -r_i + \sum_j b_j
\Omega(r_j - r_i - d_{ij})`, so ``"dual_gradient"`` uses
:math:`\hat r_i = r_i - \sum_j b_j\,\Omega_\varepsilon(r_j - r_i - d_{ij})` (obtained by
autograd through the same :func:`~wail_ref.regularized.ot_dual_objective`). With it, exact-mode
WAIL is mirror descent on the convex program :math:`\min_\pi -\lambda H(\pi) +
W_\varepsilon(\rho_\pi, \rho_E)`; with the potential alone its fixed point differs by the
penalty term, which vanishes with :math:`\varepsilon` (tests quantify both).

**Pairs never sampled** (sampled mode). :math:`L` does not depend on :math:`r(x)` for pairs in
neither minibatch, so a tabular reward leaves them at their initial value. With
``fill_unseen=True`` the policy instead sees the c-transform (McShane 1-Lipschitz extension)
:math:`\hat r(x) = \max_{y\in\mathrm{supp}\,b} r(y) - d(x, y)`, the value the exact mode assigns
such a pair as :math:`\varepsilon\to 0` and the tabular stand-in for the generalisation of the
paper's network.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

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
from wail_ref.costs import euclidean_cost
from wail_ref.mdp import FiniteMDP
from wail_ref.occupancy import Trajectories, occupancy_measure
from wail_ref.planning import soft_policy_evaluation

__all__ = ["WAIL"]

POLICY_REWARDS = ("potential", "dual_gradient")
REGULARIZATIONS = ("l2", "entropic")  # as wail_ref.regularized (imported lazily: torch)


@dataclass(frozen=True)
class WAIL:
    r"""Wasserstein Adversarial Imitation Learning (Algorithm 1), tabular.

    Attributes
    ----------
    mode : ``"sampled"`` (the paper's algorithm: rollouts and expert minibatches) or
        ``"exact"`` (exact occupancy measures and soft values; uses ``mdp.P``).
    n_iterations : outer iterations k of Algorithm 1.
    epsilon : regularisation :math:`\varepsilon > 0` of :math:`\Omega_{d,\varepsilon}`.
    regularization : ``"l2"`` (paper's choice) or ``"entropic"``.
    entropy_weight : :math:`\lambda \ge 0` of Eq. (policy_gradient).
    reward_lr : Adam learning rate :math:`\alpha` of the OT step.
    reward_steps : Adam steps on the reward per iteration.
    reward_solver : ``"adam"`` (Algorithm 1's ascent steps) or ``"lbfgs"`` (warm-started
        L-BFGS to the best response each iteration: the idealised inner loop, used to check the
        limit of exact mode against the convex program).
    step_size : natural-gradient step :math:`\eta'` (``step_size * lambda / (1 - gamma) <= 1``).
    max_kl : trust region :math:`\delta` on the mean KL (None: none).
    n_rollouts, horizon : sampled mode, trajectories per iteration and their length.
    expert_batch_size : sampled mode, expert pairs per minibatch (None: all demonstrations).
    policy_reward : ``"potential"`` (paper) or ``"dual_gradient"`` (module docstring).
    fill_unseen : sampled mode, c-transform fill of never-sampled pairs (module docstring).
    action_scale : weight of the action features in the ground cost (``sa_features``).
    """

    mode: str = "sampled"
    n_iterations: int = 150
    epsilon: float = 0.05
    regularization: str = "l2"
    entropy_weight: float = 0.01
    reward_lr: float = 0.1
    reward_steps: int = 5
    reward_solver: str = "adam"
    step_size: float = 1.0
    max_kl: float | None = 0.1
    n_rollouts: int = 10
    horizon: int = 50
    expert_batch_size: int | None = None
    policy_reward: str = "potential"
    fill_unseen: bool = True
    action_scale: float = 1.0
    name: str = "WAIL"

    def _validate(self, gamma: float) -> float:
        alpha = check_common(
            self.n_iterations, self.entropy_weight, self.step_size, gamma, self.mode
        )
        check_positive(self.epsilon, "epsilon")
        if self.regularization not in REGULARIZATIONS:
            raise ValueError(
                f"regularization: expected one of {REGULARIZATIONS}, got {self.regularization!r}"
            )
        check_positive(self.reward_lr, "reward_lr")
        check_int(self.reward_steps, "reward_steps", minimum=1)
        if self.reward_solver not in ("adam", "lbfgs"):
            raise ValueError(
                f"reward_solver: expected 'adam' or 'lbfgs', got {self.reward_solver!r}"
            )
        if self.max_kl is not None:
            check_positive(self.max_kl, "max_kl")
        check_int(self.n_rollouts, "n_rollouts", minimum=1)
        check_int(self.horizon, "horizon", minimum=1)
        if self.expert_batch_size is not None:
            check_int(self.expert_batch_size, "expert_batch_size", minimum=1)
        if self.policy_reward not in POLICY_REWARDS:
            raise ValueError(
                f"policy_reward: expected one of {POLICY_REWARDS}, got {self.policy_reward!r}"
            )
        check_positive(self.action_scale, "action_scale")
        return alpha

    def fit(
        self, mdp: FiniteMDP, demonstrations: Trajectories | np.ndarray, seed: int = 0
    ) -> LearnerResult:
        r"""Run Algorithm 1 from the uniform policy and a zero reward.

        Parameters
        ----------
        mdp : FiniteMDP with state and action features (its ``reward`` is never read).
        demonstrations : :class:`~wail_ref.occupancy.Trajectories`, or an (S, A) expert
            occupancy measure :math:`\rho_E` (sums to 1).
        seed : int, seeds the rollouts and minibatches.

        Returns
        -------
        LearnerResult(policy (S, A) = the last iterate, reward (S, A) = the ergodic average of
        the reward the policy steps saw over the second half of the iterations, info) with info
        keys ``wall_time_s``, ``env_samples``, ``iterations``, ``uses_model``,
        ``dual_objective`` (per-iteration :math:`L`, list), ``step_taken`` (per-iteration
        natural-gradient step after the KL bisection), ``potential`` (the raw :math:`r_w`) and
        ``reward_average`` (= ``reward``; the ergodic average converges for convex-concave
        games where the last iterate of gradient descent-ascent may cycle) and ``reward_last``
        (the reward of the last policy step; re-optimising it transfers much worse, see
        ``studies/tabular_experiments/tabular_scores.json``).
        """
        import torch  # lazily, so that ``import wail_ref`` needs no torch

        from wail_ref.regularized import ot_dual_objective

        timer = Timer()
        mdp, demos, seed = check_fit_args(mdp, demonstrations, seed)
        alpha = self._validate(mdp.gamma)
        check_rollout_memory("WAIL", self.n_rollouts, self.horizon, mdp, self.mode)
        rng = np.random.default_rng(seed)
        S, A = mdp.n_states, mdp.n_actions
        n = S * A
        cost_np = euclidean_cost(mdp.sa_features(self.action_scale))
        cost = torch.from_numpy(cost_np)
        rho_e = expert_occupancy(mdp, demos).ravel()
        r = torch.zeros(n, dtype=torch.float64, requires_grad=True)
        opt = Adam(n, self.reward_lr)
        pi = uniform_policy(mdp)
        seen = np.zeros(n, dtype=bool)
        v_crit = np.zeros(S)
        env_samples = 0
        history: list[float] = []
        steps: list[float] = []
        r_hat = np.zeros((S, A))
        r_avg = np.zeros((S, A))
        for k in range(self.n_iterations):
            # ---- sample X ~ rho_pi (or use it exactly) and Y ~ rho_E
            if self.mode == "exact":
                a = occupancy_measure(mdp, pi).ravel()
                batch = None
            else:
                batch = rollout(mdp, pi, self.n_rollouts, self.horizon, rng)
                env_samples += batch.n_samples
                a = batch.occupancy.ravel()
            b = rho_e
            if self.mode == "sampled" and self.expert_batch_size is not None:
                b = rng.multinomial(self.expert_batch_size, rho_e) / self.expert_batch_size
            I, J = np.flatnonzero(a > 0), np.flatnonzero(b > 0)
            seen[I] = True
            seen[J] = True
            a_t = torch.from_numpy(a[I] / a[I].sum())
            b_t = torch.from_numpy(b[J] / b[J].sum())
            c_ij = cost[I][:, J]
            I_t, J_t = torch.from_numpy(I), torch.from_numpy(J)
            # ---- OT step on the reward: ascent on Eq. (reg_ot)
            if self.reward_solver == "lbfgs":
                self._best_response(r, I_t, J_t, c_ij, a_t, b_t)
            else:
                for _ in range(self.reward_steps):
                    obj = ot_dual_objective(
                        r[I_t], r[J_t], c_ij, self.epsilon, self.regularization, a_t, b_t
                    )
                    (grad,) = torch.autograd.grad(obj, r)
                    with torch.no_grad():
                        r += torch.from_numpy(opt.ascent_step(grad.numpy()))
            with torch.no_grad():
                obj = ot_dual_objective(
                    r[I_t], r[J_t], c_ij, self.epsilon, self.regularization, a_t, b_t
                )
            history.append(float(obj))
            r_hat = self._policy_reward(r, b_t, J_t, cost, seen, J, cost_np).reshape(S, A)
            # ---- KL-constrained natural-gradient step on r_hat - lambda log pi_old
            if self.mode == "exact":
                _, q = soft_policy_evaluation(mdp, pi, r_hat, alpha)
                d = a.reshape(S, A).sum(axis=1)
                new_pi, eta = mirror_policy_step(
                    pi, q, alpha, self.step_size, state_weights=d, max_kl=self.max_kl
                )
            else:
                q, mask, v_hat = monte_carlo_q(mdp, batch, r_hat, pi, alpha, v_crit)
                v_crit = np.where(np.isnan(v_hat), v_crit, v_hat)
                d = batch.occupancy.sum(axis=1)
                new_pi, eta = mirror_policy_step(
                    pi, q, alpha, self.step_size, state_weights=d, max_kl=self.max_kl, mask=mask
                )
            steps.append(eta)
            pi = new_pi
            if k >= self.n_iterations // 2:  # ergodic average of the second half
                r_avg += (r_hat - r_avg) / (k - self.n_iterations // 2 + 1)
        info = {
            "wall_time_s": timer.elapsed(),
            "env_samples": int(env_samples),
            "iterations": self.n_iterations,
            "uses_model": self.mode == "exact",
            "dual_objective": history,
            "step_taken": steps,
            "potential": r.detach().numpy().reshape(S, A).copy(),
            "reward_average": r_avg,
        }
        info["reward_last"] = r_hat
        return LearnerResult(pi, r_avg, info)

    def _best_response(self, r, I_t, J_t, c_ij, a_t, b_t) -> None:
        """Warm-started L-BFGS maximisation of :math:`L` over ``r`` (in place)."""
        import torch  # lazy: `import wail_ref` needs no torch

        from wail_ref.regularized import ot_dual_objective

        x0 = r.detach().numpy().copy()

        def neg(x: np.ndarray) -> tuple[float, np.ndarray]:
            rt = torch.from_numpy(x).requires_grad_(True)
            obj = ot_dual_objective(
                rt[I_t], rt[J_t], c_ij, self.epsilon, self.regularization, a_t, b_t
            )
            (grad,) = torch.autograd.grad(obj, rt)
            return -float(obj.detach()), -grad.numpy()

        res = minimize(
            neg,
            x0,
            jac=True,
            method="L-BFGS-B",
            options={"maxiter": 500, "gtol": 1e-11, "ftol": 1e-15},
        )
        with torch.no_grad():
            r.copy_(torch.from_numpy(res.x))

    def _policy_reward(self, r, b_t, J_t, cost, seen, J, cost_np) -> np.ndarray:
        """The reward the policy step sees (module docstring: ``policy_reward``, fill)."""
        import torch  # lazy: `import wail_ref` needs no torch

        from wail_ref.regularized import ot_dual_objective

        if self.policy_reward == "dual_gradient":
            n = r.shape[0]
            a_all = torch.full((n,), 1.0 / n, dtype=torch.float64, requires_grad=True)
            r_d = r.detach()
            obj = ot_dual_objective(
                r_d, r_d[J_t], cost[:, J_t], self.epsilon, self.regularization, a_all, b_t
            )
            (grad_a,) = torch.autograd.grad(obj, a_all)
            out = -grad_a.numpy().copy()  # -dW/da_i = r_i - sum_j b_j Omega(...)
        else:
            out = r.detach().numpy().copy()
        if self.mode == "sampled" and self.fill_unseen and not seen.all():
            r_np = r.detach().numpy()
            fill = (r_np[J][None, :] - cost_np[:, J]).max(axis=1)  # c-transform on supp b
            out = np.where(seen, out, fill)
        return out
