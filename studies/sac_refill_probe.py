"""Why a SAC expert run collapses after a resume that refills its replay buffer.

A resume that cannot load ``replay_buffer.pkl`` refills a fresh buffer (``continuous.experts.sac``)
and then updates as before; on Humanoid-v5 at 487,548 steps the deterministic evaluation falls
from about 4,000 to under 1,000 within a few thousand updates (``studies.sac_resume``). This
probe takes one checkpoint and, for each variant below, restores it, fills a fresh buffer *without
updates* in the variant's way, then runs the variant's gradient-update schedule (stable-baselines3's
``SAC.train``, no environment steps in between), evaluating the deterministic policy after
``--eval-at`` updates, with the same evaluation seeds in every variant. It records the
evaluation return and episode length, the critic / actor losses and alpha (means over the
updates since the previous evaluation), how far the actor and critic parameters moved from the
checkpoint (L2 norm over all their weights), and the critic loss the run last logged before its
checkpoint (``log.jsonl``: on the buffer it then had).

Variants (``--variants``; the fill size ``R`` is ``--refill``):

* ``policy``: ``R`` steps of the current stochastic policy (what a resume does), then standard updates;
* ``policy_noise``: the policy with per-episode Gaussian action noise, sigma ~ U[0, 0.5] on the
  actions scaled to [-1, 1] (:class:`EpisodeNoise`);
* ``older_actors``: half of ``R`` from the actors of the ``--older`` checkpoints (equal shares),
  half from the current policy: a buffer of several policies, as the lost one was;
* ``uniform_quarter``: a quarter uniform random actions, three quarters the policy;
* ``policy_large``: ``8 R`` steps of the policy (buffer size);
* ``frozen_critic``: the policy's ``R`` steps; updates of the actor and alpha only (critic
  learning rate 0, target critics frozen);
* ``critic_warmup``: the policy's ``R`` steps; first ``max(eval_at)`` updates of the critics only
  (actor and alpha learning rate 0), then as many standard updates;
* ``lr_x0.1``: the policy's ``R`` steps; standard updates at a tenth of every learning rate;
* ``restored`` (needs ``--saved-buffer``, the ``replay_buffer.pkl`` written at the stop that
  wrote ``checkpoint.pt``): the buffer the run had, then standard updates (the control: a resume
  that loads it);
* ``saved_sample``: ``R / 5`` transitions drawn uniformly from the saved buffer, then ``R``
  steps of the policy: does a small remnant of the data the critic was trained on prevent the
  collapse?

Run: ``python -m studies.sac_refill_probe RUN_DIR [--older CK.pt ...]`` (``RUN_DIR`` with
``checkpoint.pt``; older checkpoints of the same run can be taken from git where a session
committed them, e.g. the Humanoid run's at steps 189,115 and 215,784: ``git show
d723137:benchmarks/results/in_progress/experts/humanoid_sac/checkpoint.pt > /tmp/ck189k.pt``
and the same with ``a18bfa7``).
Results merge into ``--out`` (default ``studies/sac_refill_probe/sac_refill_probe.json``) by
(env_id, checkpoint step, variant), so the variants can be run in separate calls. Needs the
``expert-sac`` extra. ``docs/results/experts.md`` quotes the file (``report.results_experts``).
"""

from __future__ import annotations

import argparse
import copy
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks._machine import machine_info
from continuous._io import atomic_write_json
from continuous.experts.sac import (
    SACConfig,
    SACRun,
    actor_policy,
    buffer_mismatch,
    load_model_state,
    model_state,
    read_log,
)
from continuous.rl.rollout import evaluate

HERE = Path(__file__).resolve().parent / "sac_refill_probe"  # this study's grids and results

ROOT = Path(__file__).resolve().parents[1]
OUT = HERE / "sac_refill_probe.json"
EVAL_SEED = 7

#: name -> (fill plan [(source, multiple of R)], update phases [(learning-rate scales of actor,
#: critic, alpha; scale of the target critics' tau)], each phase ``max(eval_at)`` updates).
#: Sources: policy, noise (:class:`EpisodeNoise`), older (the ``--older`` actors), uniform,
#: saved (the ``--saved-buffer`` as it is), saved_sample (drawn from it).
STANDARD = ((1.0, 1.0, 1.0), 1.0)
VARIANTS: dict[str, tuple[list, list]] = {
    "policy": ([("policy", 1.0)], [STANDARD]),
    "policy_noise": ([("noise", 1.0)], [STANDARD]),
    "older_actors": ([("older", 0.5), ("policy", 0.5)], [STANDARD]),
    "uniform_quarter": ([("uniform", 0.25), ("policy", 0.75)], [STANDARD]),
    "policy_large": ([("policy", 8.0)], [STANDARD]),
    "frozen_critic": ([("policy", 1.0)], [((1.0, 0.0, 1.0), 0.0)]),
    "critic_warmup": ([("policy", 1.0)], [((0.0, 1.0, 0.0), 1.0), STANDARD]),
    "lr_x0.1": ([("policy", 1.0)], [((0.1, 0.1, 0.1), 1.0)]),
    "restored": ([("saved", 1.0)], [STANDARD]),
    "saved_sample": ([("saved_sample", 0.2), ("policy", 1.0)], [STANDARD]),
}
#: What a fill source needs from the command line.
NEEDS = {"older": "older", "saved": "saved_buffer", "saved_sample": "saved_buffer"}


class EpisodeNoise:
    """Action noise in stable-baselines3's ``ActionNoise`` protocol (called every step,
    ``reset()`` at each episode's end and at the start of ``learn``): each episode draws
    :math:`\\sigma \\sim U[0, \\sigma_{\\max}]`, each step adds :math:`\\mathcal N(0, \\sigma^2 I)`
    to the action scaled to :math:`[-1, 1]^d` (stable-baselines3 clips the sum)."""

    def __init__(self, sigma_max: float, dim: int, seed: int):
        self.sigma_max, self.dim = float(sigma_max), int(dim)
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        self.sigma = float(self.rng.uniform(0.0, self.sigma_max))

    def __call__(self) -> np.ndarray:
        return (self.sigma * self.rng.standard_normal(self.dim)).astype(np.float32)


def _actor_state(ck: dict) -> dict:
    return {k[len("actor."):]: v for k, v in ck["params"]["policy"].items() if k.startswith("actor.")}


def _distance(module: torch.nn.Module, ref: dict) -> float:
    return float(torch.sqrt(sum(((p.detach() - ref[k]) ** 2).sum()
                                for k, p in module.state_dict().items())))


class Probe:
    """A checkpoint loaded into a stable-baselines3 SAC (no refill), and what the variants need."""

    def __init__(self, run_dir: Path, older: list[Path], saved_buffer: Path | None = None):
        ck = torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=False)
        if ck.get("learner") != "sac":
            raise ValueError(f"run_dir: {run_dir} holds no SAC checkpoint (learner {ck.get('learner')!r})")
        self.at = int(ck["num_timesteps"])
        self.tmp = Path(tempfile.mkdtemp(prefix="sac_refill_probe_"))
        shutil.copytree(run_dir, self.tmp / "run", ignore=shutil.ignore_patterns("replay_buffer.pkl"))
        fields = SACConfig.__dataclass_fields__
        c = {k: v for k, v in ck["config"].items() if k in fields} | {
            "run_dir": str(self.tmp / "run"), "steps": self.at, "keep_replay_buffer": False,
            "replace_shipped": False, "out_dir": ""}
        self.cfg = SACConfig(**c)
        self.run = SACRun(self.cfg, log=lambda *_: None)  # steps == checkpoint: no refill
        self.model, self.spec = self.run.model, self.run.spec
        self.state = copy.deepcopy(model_state(self.model))
        self.actor0 = copy.deepcopy(self.model.actor.state_dict())
        self.critic0 = copy.deepcopy(self.model.critic.state_dict())
        self.older = []
        for p in older:
            o = torch.load(p, map_location="cpu", weights_only=False)
            if o.get("env_id") != ck["env_id"]:
                raise ValueError(f"older: {p} is a {o.get('env_id')} checkpoint, not {ck['env_id']}")
            self.older.append((int(o["num_timesteps"]), _actor_state(o)))
        self.env_id = ck["env_id"]
        # the critic loss the run logged last before its checkpoint (on the buffer it had)
        log = read_log(run_dir / "log.jsonl")
        before = [x for x in log if x["steps"] <= self.at and x.get("sac/critic_loss") is not None]
        self.logged = ({"steps": before[-1]["steps"], "critic_loss": before[-1]["sac/critic_loss"]}
                       if before else None)
        self.own, self.saved = self.model.replay_buffer, None
        if saved_buffer is not None:
            # stable-baselines3 is the optional extra expert-sac: imported where it is used
            from stable_baselines3.common.save_util import load_from_pkl

            rb = load_from_pkl(saved_buffer)
            why = buffer_mismatch(ck, rb)
            if why is not None:
                raise ValueError(f"saved_buffer: {saved_buffer} was not written with the "
                                 f"checkpoint of step {self.at}: {why}")
            self.saved = rb

    def close(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)

    def _collect(self, steps: int, actor: dict | None = None, noise=None, uniform: bool = False):
        m = self.model
        m.actor.load_state_dict(actor if actor is not None else self.actor0)
        saved = m.learning_starts, m.gradient_steps, m.action_noise
        m.gradient_steps, m.action_noise = 0, noise
        m.learning_starts = m.num_timesteps + steps + 1 if uniform else 0
        try:
            m.learn(steps, reset_num_timesteps=False)
        finally:
            m.learning_starts, m.gradient_steps, m.action_noise = saved
            m.actor.load_state_dict(self.actor0)

    def fill(self, plan: list, refill: int) -> dict:
        """Restore the checkpoint, empty the buffer, fill it by ``plan``; what went in."""
        m = self.model
        load_model_state(m, copy.deepcopy(self.state))
        m.replay_buffer = self.own
        m.replay_buffer.reset()
        m.env.seed(self.cfg.seed + 1000)  # every variant's fill starts from the same episode
        t = time.time()
        for source, share in plan:
            n = round(share * refill)
            if source == "older":
                if not self.older:
                    raise ValueError("older_actors needs --older checkpoints")
                for _, actor in self.older:
                    self._collect(n // len(self.older), actor=actor)
            elif source == "saved":
                m.replay_buffer = self.saved  # only sampled from, never written
            elif source == "saved_sample":
                self._sample_saved(n)
            elif source == "noise":
                self._collect(n, noise=EpisodeNoise(0.5, self.spec.act_dim, seed=self.cfg.seed + 1))
            else:
                self._collect(n, uniform=source == "uniform")
        rb = m.replay_buffer
        k = rb.buffer_size if rb.full else rb.pos
        return {"transitions": int(k), "fill_s": round(time.time() - t, 1),
                "reward_mean": float(rb.rewards[:k].mean()), "done_fraction": float(rb.dones[:k].mean())}

    def _sample_saved(self, n: int) -> None:
        """Copy ``n`` transitions drawn uniformly without replacement from the saved buffer to
        the front of the (empty) own buffer."""
        src, dst = self.saved, self.own
        size = src.buffer_size if src.full else src.pos
        idx = np.random.default_rng(self.cfg.seed + 2).choice(size, size=min(n, size), replace=False)
        for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
            getattr(dst, name)[: len(idx)] = getattr(src, name)[idx]
        dst.pos = len(idx)

    def evaluate(self, episodes: int) -> tuple[float, float]:
        ev = evaluate(actor_policy(self.model, self.spec), self.spec, episodes, seed=EVAL_SEED)
        return float(ev.mean), float(np.mean(ev.lengths))

    def updates(self, phases: list, eval_at: list[int], episodes: int) -> list[dict]:
        """Run the update phases (``max(eval_at)`` updates each), evaluating after 0 updates
        and after each ``eval_at`` count within each phase."""
        m, lr = self.model, self.cfg.learning_rate
        tau0 = m.tau
        default = m._update_learning_rate
        rows, done = [], 0

        def row():
            r, length = self.evaluate(episodes)
            v = m.logger.name_to_value if done else {}
            rows.append({"updates": done, "return": r, "length": length,
                         "critic_loss": v.get("train/critic_loss"), "actor_loss": v.get("train/actor_loss"),
                         "ent_coef": v.get("train/ent_coef"),
                         "actor_moved": _distance(m.actor, self.actor0),
                         "critic_moved": _distance(m.critic, self.critic0)})
        row()
        m._update_learning_rate = lambda _opts: None  # the phase's rates, set below, stay
        try:
            for (sa, sc, se), st in phases:
                for opt, s in ((m.actor.optimizer, sa), (m.critic.optimizer, sc),
                               (m.ent_coef_optimizer, se)):
                    for g in opt.param_groups:
                        g["lr"] = lr * s
                m.tau = tau0 * st
                start = done
                for target in sorted(eval_at):
                    m.train(start + target - done, self.cfg.batch_size)
                    done = start + target
                    row()
        finally:
            m._update_learning_rate, m.tau = default, tau0
        return rows


def merge(old: list[dict], new: list[dict]) -> list[dict]:
    """``old`` records whose (env_id, checkpoint_step, variant) ``new`` does not hold, then ``new``."""
    key = lambda r: (r["env_id"], r["checkpoint_step"], r["variant"])  # noqa: E731
    have = {key(r) for r in new}
    return [r for r in old if key(r) not in have] + new


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.sac_refill_probe", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path)
    p.add_argument("--older", type=Path, nargs="*", default=[], help="older checkpoint.pt files of the run")
    p.add_argument("--saved-buffer", type=Path, default=None,
                   help="replay_buffer.pkl written with RUN_DIR's checkpoint (variants restored, saved_sample)")
    p.add_argument("--variants", default=None,
                   help="comma-separated (default: all that the given --older / --saved-buffer allow)")
    p.add_argument("--refill", type=int, default=50_000, help="fill size R (default 50000)")
    p.add_argument("--eval-at", default="1000,3000", help="update counts to evaluate at (default 1000,3000)")
    p.add_argument("--episodes", type=int, default=10, help="episodes per evaluation (default 10)")
    p.add_argument("--out", type=Path, default=OUT)
    a = p.parse_args(argv)
    try:
        given = {"older": bool(a.older), "saved_buffer": a.saved_buffer is not None}
        allowed = [v for v, (plan, _) in VARIANTS.items()
                   if all(given[NEEDS[s]] for s, _ in plan if s in NEEDS)]
        names = allowed if a.variants is None else [v for v in a.variants.split(",") if v]
        bad = [v for v in names if v not in VARIANTS]
        if bad or not names:
            raise ValueError(f"--variants: unknown {bad or 'empty'}; known: {', '.join(VARIANTS)}")
        eval_at = [int(x) for x in a.eval_at.split(",")]
        if min(eval_at) < 1 or a.refill < 1 or a.episodes < 1:
            raise ValueError("--eval-at, --refill and --episodes must be >= 1")
        need = [v for v in names if v in VARIANTS and v not in allowed]
        if need:
            raise ValueError(f"--variants: {need} need --older / --saved-buffer")
        probe = Probe(a.run_dir, a.older, a.saved_buffer)
    except (OSError, ValueError, KeyError, ImportError) as e:  # ImportError: no expert-sac extra
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    torch.set_num_threads(1)
    old = json.loads(a.out.read_text())["records"] if a.out.is_file() else []
    new = []
    try:
        for name in names:
            plan, phases = VARIANTS[name]
            filled = probe.fill(plan, a.refill)
            rows = probe.updates(phases, eval_at, a.episodes)
            new.append({"env_id": probe.env_id, "checkpoint_step": probe.at, "variant": name,
                        "refill": a.refill, "fill": filled, "eval_episodes": a.episodes,
                        "logged_before_checkpoint": probe.logged,
                        "older_steps": [s for s, _ in probe.older] if name == "older_actors" else [],
                        "rows": rows})
            print(f"{name}: " + ", ".join(f"{r['updates']}: {r['return']:.0f}" for r in rows), flush=True)
            atomic_write_json({"machine": machine_info(), "records": merge(old, new)}, a.out, allow_nan=False)
    finally:
        probe.close()
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
