"""Neural WAIL, GAIL and BC on gymnasium (MuJoCo and classic control), TRPO+GAE policies.

``continuous.WAIL``, ``continuous.GAIL``, ``continuous.BC`` and ``continuous.soft_rl`` are the
learners of :mod:`continuous.learners` (the interface of ``wail_ref.algorithms``), imported on
first use so that ``import continuous.envs`` stays light.
"""

_LEARNERS = ("BC", "GAIL", "WAIL", "LearnedReward", "NeuralLearnerResult", "fit_potential",
             "soft_rl")
__all__ = list(_LEARNERS)


def __getattr__(name: str):
    if name in _LEARNERS:
        # PEP 562: learners needs torch; `import continuous.config` / `.envs` must not
        from continuous import learners

        return getattr(learners, name)
    raise AttributeError(f"module 'continuous' has no attribute {name!r}")
