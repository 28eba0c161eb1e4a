r"""Where the absorbing state's potential sits early in WAIL training, and what moves it.

With absorbing states (:mod:`continuous.rewards`) a terminated episode continues in
:math:`s_\text{abs}`, whose reward-net input is :math:`[0, \phi]`: zero features (after
standardisation: the expert's centroid) and the indicator :math:`\phi` (``absorbing_input``
``"flag"``: 1, DAC's; ``"cost"``: the absorbing cost :math:`c`, the ground cost's distance).
The dual ascent pushes the potential up on expert samples and down on policy samples; early on
a falling Humanoid's occupancy is ~97% absorbing, so the absorbing potential should fall
fastest. This probe runs the training loop of :class:`continuous.train.Trainer` (BC
initialisation, then adversarial iterations, the run's own code) and records after every
iteration, on that iteration's whole rollout and the whole expert sample:

* ``r_abs`` (the potential at the absorbing input), ``r_center`` (at the real input
  :math:`\tilde x = 0`, the expert's centroid), the weighted means ``r_expert`` and
  ``r_policy_real`` (real policy samples), ``gap_real_minus_abs`` = ``r_policy_real - r_abs``
  (negative: dying pays more than the policy's own states);
* cosines between parameter gradients: :math:`\nabla_\theta r(s_\text{abs})` against
  :math:`\nabla_\theta \mathbb E_{\text{expert}}[r]` and against
  :math:`\nabla_\theta \mathbb E_{\text{policy, real}}[r]` (which samples' updates carry the
  absorbing value along);
* the mean norm of the standardised features of expert and real policy samples (how far they
  are from the centroid where the absorbing input's features sit), episode length, absorbing
  mass of the policy occupancy.

The runs are the CLI's (same seed, same numbers as ``python -m continuous.train``'s first
iterations; test: tests/test_survival_trap.py). ::

    python -m studies.survival_trap [--env humanoid] [--seeds 1 0 2]
        [--inputs flag cost] [--iterations 25] [--out studies/survival_trap/absorbing_input_probe.json]

A rerun replaces the records of the (env, seed, input) it ran.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from benchmarks._machine import machine_info
from continuous._io import atomic_write_json
from continuous.rewards import reward_inputs, rollout_samples
from continuous.train import TrainConfig
from continuous.trainer import Trainer, TrainerCallback

HERE = Path(__file__).resolve().parent / "survival_trap"  # this study's grids and results

NAME = "absorbing_input_probe"


def _cos(a, b) -> float:
    return float(a @ b / (a.norm() * b.norm() + 1e-30))


def probe(cfg, iterations: int, log=print) -> list[dict]:
    """Run ``iterations`` adversarial iterations of a WAIL :class:`~continuous.train.TrainConfig`
    (after its BC initialisation) and return one record per iteration (module docstring)."""
    if cfg.algo != "wail" or not cfg.absorbing:
        raise ValueError("probe: needs a WAIL config with absorbing states")
    seen = {}

    class KeepBatch(TrainerCallback):
        def on_collect(self, trainer, batch):
            seen["batch"] = batch

    tr = Trainer(cfg, None, callbacks=[KeepBatch()])
    tr.pretrain()
    net, sc, ex = tr.reward_net, tr.scaler, tr.expert
    params = list(net.parameters())

    def grad(x: torch.Tensor) -> torch.Tensor:
        return torch.cat([g.reshape(-1) for g in torch.autograd.grad(x, params)])

    def mean_r(s, mask):
        w = s.weights[mask] / s.weights[mask].sum()
        return (w.float() * net(reward_inputs(s.features[mask], s.absorbing[mask], sc))).sum()

    d = ex.features.shape[1]
    abs_in = reward_inputs(torch.zeros(1, d), torch.ones(1, dtype=torch.bool), sc)
    ctr_in = reward_inputs(sc.mean[None].float(), torch.zeros(1, dtype=torch.bool), sc)
    out = []
    try:
        for it in range(iterations):
            m = tr.adversarial_iteration()
            src = rollout_samples(seen["batch"], tr.spec, True)
            pr, er = ~src.absorbing, ~ex.absorbing
            r_abs = net(abs_in)[0]
            r_e, r_p = mean_r(ex, er), mean_r(src, pr)
            g_abs = grad(r_abs)
            with torch.no_grad():
                z_e = sc(ex.features[er]).double().norm(dim=1).mean()
                z_p = sc(src.features[pr]).double().norm(dim=1).mean()
                rec = {"iteration": it + 1, "steps": tr.steps_done,
                       "episode_length": m.get("train/episode_length"),
                       "abs_mass_policy": float(src.weights[src.absorbing].sum()),
                       "r_abs": float(r_abs), "r_center": float(net(ctr_in)[0]),
                       "r_expert": float(r_e), "r_policy_real": float(r_p),
                       "gap_real_minus_abs": float(r_p - r_abs),
                       "logged_abs_potential_gap": m.get("wail/abs_potential_gap"),
                       "logged_dual_objective": m["wail/dual_objective"],
                       "norm_z_expert": float(z_e), "norm_z_policy": float(z_p)}
            rec["cos_abs_expert"] = _cos(g_abs, grad(r_e))
            rec["cos_abs_policy_real"] = _cos(g_abs, grad(r_p))
            out.append(rec)
            ln = rec["episode_length"]
            log(f"iteration {rec['iteration']}: length "
                f"{'-' if ln is None else f'{ln:.1f}'}, gap "
                f"{rec['gap_real_minus_abs']:+.2f}, r_abs {rec['r_abs']:.2f}, cos(abs, expert) "
                f"{rec['cos_abs_expert']:+.2f}, cos(abs, policy) {rec['cos_abs_policy_real']:+.2f}")
    finally:
        tr.sampler.close()
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.survival_trap",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="humanoid")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 0, 2])
    p.add_argument("--inputs", nargs="+", default=["flag", "cost"], choices=["flag", "cost"])
    p.add_argument("--iterations", type=int, default=25)
    p.add_argument("--demo-subsample", type=int, default=20)
    p.add_argument("--epsilon", type=float, default=1e-3)
    p.add_argument("--out", default=str(HERE / f"{NAME}.json"))
    a = p.parse_args(argv)
    out = Path(a.out)
    doc = json.loads(out.read_text()) if out.is_file() else {"records": []}
    for seed in a.seeds:
        for inp in a.inputs:
            cfg = TrainConfig(env=a.env, algo="wail", demos=1, seed=seed,
                              demo_subsample=a.demo_subsample, epsilon=a.epsilon,
                              absorbing_input=inp, progress=False)
            print(f"{a.env} seed {seed} absorbing_input {inp}")
            rows = probe(cfg, a.iterations)
            rec = {"env": a.env, "seed": seed, "absorbing_input": inp,
                   "demo_subsample": a.demo_subsample, "epsilon": a.epsilon,
                   "iterations": rows}
            doc["records"] = [r for r in doc["records"] if (r["env"], r["seed"],
                              r["absorbing_input"]) != (a.env, seed, inp)] + [rec]
            doc.update(benchmark=NAME, machine=machine_info())
            atomic_write_json(doc, out)  # after every run: nothing measured is lost
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
