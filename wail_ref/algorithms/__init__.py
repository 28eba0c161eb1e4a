r"""Tabular imitation learners behind one interface: WAIL (Algorithm 1), GAIL, BC, MCE-IRL.

Every learner is a frozen dataclass of hyper-parameters with
``fit(mdp, demonstrations, seed=0) -> LearnerResult(policy, reward, info)``; ``info`` always
holds ``wall_time_s``, ``env_samples`` (environment transitions the learner sampled),
``iterations`` and ``uses_model`` (whether it read the transition kernel). Demonstrations are
:class:`~wail_ref.occupancy.Trajectories` (or an exact (S, A) expert occupancy measure).
The tabular natural-gradient / KL-constrained policy step shared by WAIL and GAIL is derived
in :mod:`wail_ref.algorithms._common`.
"""

from wail_ref.algorithms._common import (
    Learner,
    LearnerResult,
    expert_occupancy,
    mirror_policy_step,
    normalized_score,
    uniform_policy,
)
from wail_ref.algorithms.bc import BC
from wail_ref.algorithms.gail import GAIL, discriminator_objective
from wail_ref.algorithms.mce_irl import MCEIRL, mce_features
from wail_ref.algorithms.wail import WAIL

__all__ = [
    "BC",
    "GAIL",
    "MCEIRL",
    "WAIL",
    "Learner",
    "LearnerResult",
    "discriminator_objective",
    "expert_occupancy",
    "mce_features",
    "mirror_policy_step",
    "normalized_score",
    "uniform_policy",
]
