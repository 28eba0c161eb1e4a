"""wail-ref: exact finite-MDP companion to Wasserstein Adversarial Imitation Learning.

Everything here works on finite MDPs with exact occupancy measures, so that every claim of
Xiao et al. (2019) can be checked against an independent computation of the same number.
The core (``mdp``, ``occupancy``, ``planning``, ``costs``, ``ot``, ``ipm``) needs no torch.
"""

from wail_ref.mdp import FiniteMDP, chain, garnet, gridworld
from wail_ref.occupancy import (
    Trajectories,
    bellman_flow_residual,
    causal_entropy,
    empirical_occupancy,
    expected_return,
    in_bellman_polytope,
    occupancy_measure,
    policy_from_occupancy,
    sample_restart_chain,
    sample_trajectories,
    state_occupancy,
    visit_frequencies,
)
from wail_ref.planning import (
    PlanningResult,
    policy_evaluation,
    soft_policy_evaluation,
    soft_value_iteration,
    temperature_for,
    value_iteration,
)

__all__ = [
    "FiniteMDP",
    "PlanningResult",
    "Trajectories",
    "bellman_flow_residual",
    "causal_entropy",
    "chain",
    "empirical_occupancy",
    "expected_return",
    "garnet",
    "gridworld",
    "in_bellman_polytope",
    "occupancy_measure",
    "policy_evaluation",
    "policy_from_occupancy",
    "sample_restart_chain",
    "sample_trajectories",
    "soft_policy_evaluation",
    "soft_value_iteration",
    "state_occupancy",
    "temperature_for",
    "value_iteration",
    "visit_frequencies",
]
