"""Policy learning: on-policy sampling (:mod:`continuous.rl.rollout`: ``Sampler``,
``RolloutBatch``, ``evaluate``), the TRPO + GAE policy step (:mod:`continuous.rl.trpo`) and
behaviour cloning (:mod:`continuous.rl.bc`). These are the learners of a policy for a given
reward or given expert actions; the imitation algorithms (:mod:`continuous.trainer`) and the
expert training (:mod:`continuous.experts`) call them. Import the modules themselves: this
package re-exports nothing, so that importing one of them loads only what it needs.
"""
