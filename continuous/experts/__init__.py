"""Expert training and export: TRPO + GAE experts on the true reward
(:mod:`continuous.experts.trpo`), the scripted controllers' export
(:mod:`continuous.experts.scripted`), soft actor-critic experts with stable-baselines3
(:mod:`continuous.experts.sac`, the optional extra ``expert-sac``) and what every exporter
writes beside its demonstrations (:mod:`continuous.experts.export`: ``stats.json``, the
published references). The command line is ``python -m continuous.expert`` (``--learner sac``
for SAC), in :mod:`continuous.expert`. This package re-exports nothing (so that
``python -m continuous.experts.sac`` runs that module without importing it twice).
"""
