"""Scripted experts (a hand-written controller instead of a trained policy; MountainCar):
:func:`export_scripted` evaluates the task's controller (:data:`continuous.networks.SCRIPTED`)
and writes its demonstrations and ``stats.json`` like the trained experts' export
(:mod:`continuous.experts.trpo`, whose :class:`~continuous.experts.trpo.ExpertConfig` it takes);
``python -m continuous.expert --env mountaincar --scripted`` from the command line.
"""

from __future__ import annotations

from continuous._io import atomic_torch_save, atomic_write_json, prepare_dir
from continuous.demos.dataset import Demonstrations, save_demos
from continuous.demos.files import DEMO_SEED
from continuous.envs import env_spec
from continuous.experts.export import EVAL_SEED, RANDOM_SEED, reference_stats, return_stats
from continuous.experts.trpo import ExpertConfig, _paths, check_expert_config
from continuous.networks import SCRIPTED
from continuous.rl.rollout import evaluate


def export_scripted(cfg: ExpertConfig, log=print) -> dict:
    """Evaluate the scripted expert of the task and write demos and stats.json (no policy
    weights: ``expert_policy.pt`` names the controller)."""
    check_expert_config(cfg)
    spec = env_spec(cfg.env)
    if spec.env_id not in SCRIPTED:
        raise ValueError(f"no scripted expert for {spec.env_id} (have {sorted(SCRIPTED)})")
    if cfg.demo_actions != "mean":
        raise ValueError("demo_actions: the scripted expert is deterministic; only 'mean' "
                         "applies")
    _, out_dir = _paths(cfg)
    pol = SCRIPTED[spec.env_id]()
    ev = evaluate(pol, spec, cfg.final_episodes, seed=EVAL_SEED)
    ev_rand = evaluate(None, spec, cfg.final_episodes, seed=RANDOM_SEED)
    demos = Demonstrations.from_policy(pol, spec, cfg.n_demos, seed=DEMO_SEED)
    prepare_dir(out_dir, "out_dir")
    atomic_torch_save({"scripted": type(pol).__name__, "env_id": spec.env_id,
                       "discrete": spec.discrete}, out_dir / "expert_policy.pt")
    save_demos(demos, out_dir / "demos.npz")
    stats = {
        "env_id": spec.env_id,
        "scripted": True,
        "how": f"scripted controller continuous.expert.{type(pol).__name__}: "
               + " ".join((type(pol).__doc__ or "").split()),
        "command": f"python -m continuous.expert --env {cfg.env} --scripted"
                   + (" --replace-shipped" if cfg.replace_shipped else ""),
        "seed": cfg.seed,
        "training_steps_total": 0,
        "training_finished": None,
        "expert_return": return_stats(ev),
        **reference_stats(ev_rand, demos, spec),
    }
    atomic_write_json(stats, out_dir / "stats.json")
    log(f"exported scripted expert to {out_dir}: {ev.mean:.1f} +- {ev.std:.1f}, "
        f"random {ev_rand.mean:.1f}")
    return stats
