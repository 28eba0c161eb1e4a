"""The neural learners meet the exact answers on small finite MDPs (the three checks of
docs/results/halves_meet.md, fast versions; the measured tables are
``benchmarks/bench_finite_mdp.py``), and their interface mirrors ``wail_ref.algorithms``."""

import dataclasses
import json

import numpy as np
import pytest
import torch

import continuous
import wail_ref
from continuous import finite_env as fe
from continuous.learners import fit_potential
from continuous.rewards import FeatureScaler, reward_inputs
from continuous.train import TrainConfig, train
from wail_ref import (
    garnet,
    occupancy_measure,
    soft_value_iteration,
    temperature_for,
    wasserstein,
)
from wail_ref.apprenticeship import gail_apprenticeship, wasserstein_apprenticeship
from wail_ref.regularized import maximize_ot_dual, ot_dual_objective

torch.set_num_threads(1)

#: settings that make one neural iteration cheap on a few-state MDP
TINY = {"n_envs": 4, "steps_per_env": 64, "vf_epochs": 3, "vf_minibatch": 128}


def _mdp(seed=0, S=4, A=2, gamma=0.8):
    return fe.onehot_mdp(garnet(S, A, 2, gamma=gamma, seed=seed))


def _policy(S, A, seed):
    return np.random.default_rng(seed).dirichlet(np.ones(A), size=S)


def _l1(mdp, pi, rho):
    return float(np.abs(occupancy_measure(mdp, pi) - rho).sum())


def _centred_distance(r, r0, w):
    d = np.ravel(r) - np.ravel(r0)
    d = d - w @ d
    return float(np.sqrt(w @ d**2))


# ------------------------------------------------------------------ check 1: the reward step


def _reward_problem():
    mdp = _mdp(seed=2)
    S, A = mdp.n_states, mdp.n_actions
    rho_pi = occupancy_measure(mdp, _policy(S, A, 0))
    rho_E = occupancy_measure(mdp, _policy(S, A, 1) ** 4 / (_policy(S, A, 1) ** 4).sum(1, keepdims=True))
    return mdp, rho_pi, rho_E, fe.onehot_cost(mdp)


def _net_table(net, S, A):
    s = fe.occupancy_samples(np.full((S, A), 1.0 / (S * A)))
    with torch.no_grad():
        return net(reward_inputs(s.features, s.absorbing, FeatureScaler.identity(S + A))).double().numpy()


def _objective(r, rho_pi, rho_E, C, eps):
    t = torch.as_tensor(r)
    return float(ot_dual_objective(t, t, torch.as_tensor(C), eps, "l2",
                                   torch.as_tensor(rho_pi.ravel()), torch.as_tensor(rho_E.ravel())))


def test_reward_step_reaches_the_exact_regularised_optimum():
    """continuous's potential network, Adam and wail_dual_objective on the exact weighted
    measures (full batch) reach maximize_ot_dual's value and potential; minibatches of 128
    (OccupancySamples.sample) land in a small noise ball around it."""
    mdp, rho_pi, rho_E, C = _reward_problem()
    S, A = mdp.n_states, mdp.n_actions
    eps = 0.1
    ex = maximize_ot_dual(rho_pi, rho_E, C, eps)
    src, tgt = fe.occupancy_samples(rho_pi), fe.occupancy_samples(rho_E)
    w = 0.5 * (rho_pi + rho_E).ravel()
    net = fit_potential(src, tgt, eps, steps=600, minibatch=None, lr=3e-3, seed=0)
    r = _net_table(net, S, A)
    assert ex.value - _objective(r, rho_pi, rho_E, C, eps) == pytest.approx(0.0, abs=2e-5)
    assert _centred_distance(r, ex.reward, w) < 0.01
    net = fit_potential(src, tgt, eps, steps=600, minibatch=128, lr=3e-3, seed=0)
    gap = ex.value - _objective(_net_table(net, S, A), rho_pi, rho_E, C, eps)
    assert 0.0 <= gap < 0.02


def test_reward_step_tends_to_the_kantorovich_potential_as_epsilon_shrinks():
    """As eps -> 0 the trained potential's transport value <r, rho_E - rho_pi> tends to W1 and
    the potential (centred) to wail_ref.wasserstein's, which is unique here (checked: the
    entropic route finds the same one)."""
    mdp, rho_pi, rho_E, C = _reward_problem()
    S, A = mdp.n_states, mdp.n_actions
    W = wasserstein(rho_pi, rho_E, C)
    w = 0.5 * (rho_pi + rho_E).ravel()
    src, tgt = fe.occupancy_samples(rho_pi), fe.occupancy_samples(rho_E)
    value_err, dist = [], []
    for eps in (0.1, 0.01):
        net = fit_potential(src, tgt, eps, steps=800, minibatch=None, lr=3e-3, seed=0)
        r = _net_table(net, S, A)
        value_err.append(abs(float(r @ (rho_E - rho_pi).ravel()) - W.value))
        dist.append(_centred_distance(r, W.potential, w))
    assert value_err[1] < 0.3 * value_err[0] and value_err[1] < 0.01
    assert dist[1] < 0.5 * dist[0] and dist[1] < 0.05


# ------------------------------------------------------------------ check 2: the policy step


def test_entropy_weight_conventions_of_both_halves_agree():
    """The learners take wail_ref's lambda and give the Trainer the per-step temperature
    lambda / (1 - gamma); TRPO with that temperature on a fixed reward converges to
    soft_value_iteration at temperature_for(lambda, gamma), not at lambda."""
    mdp = _mdp(seed=3, gamma=0.8)
    d = fe.sample_demonstrations(fe.register_finite_mdp(mdp), _policy(4, 2, 0), 2, seed=0)
    cfg = continuous.WAIL(entropy_weight=0.1).train_config(mdp, d, seed=0)
    assert cfg.entropy_weight == pytest.approx(temperature_for(0.1, 0.8)) == pytest.approx(0.5)
    assert cfg.gamma == 0.8 and cfg.standardize is False
    reward = np.random.default_rng(3).uniform(size=(4, 2))
    alpha = temperature_for(0.1, 0.8)
    rho_right = occupancy_measure(mdp, soft_value_iteration(mdp, reward, alpha).policy)
    rho_wrong = occupancy_measure(mdp, soft_value_iteration(mdp, reward, 0.1).policy)
    assert np.abs(rho_right - rho_wrong).sum() > 0.15
    res = continuous.soft_rl(mdp, reward, alpha, steps=25 * 256, seed=0,
                             config={**TINY, "max_kl": 0.05})
    tail = np.mean([occupancy_measure(mdp, p) for p in res.info["policy_tables"][-10:]], axis=0)
    assert np.abs(tail - rho_right).sum() < 0.06  # measured 0.026
    assert np.abs(tail - rho_wrong).sum() > 4 * np.abs(tail - rho_right).sum()
    assert _l1(mdp, res.info["policy_tables"][0], rho_right) > np.abs(tail - rho_right).sum()


# ------------------------------------------------------------------ check 3: the whole loop


def _loop_problem():
    mdp = _mdp(seed=5, S=3, A=2, gamma=0.8)
    env_id = fe.register_finite_mdp(mdp)
    expert = soft_value_iteration(mdp, mdp.reward, 0.05).policy
    demos = fe.sample_demonstrations(env_id, expert, 40, seed=0)
    return mdp, demos, fe.demonstrations_occupancy(demos, 3, 2)


def _tail_l1(mdp, res, target, k=10):
    """l1 distance of the average occupancy of the last k iterates (the mixture policy) to
    ``target``: the last iterate of the adversarial loop oscillates around it."""
    occ = np.mean([occupancy_measure(mdp, p) for p in res.info["policy_tables"][-k:]], axis=0)
    return float(np.abs(occ - target).sum())


FAST_LOOP = {"steps": 25 * 256, "reward_lr": 1e-3, "reward_steps": 10, "reward_minibatch": 128,
             "max_kl": 0.05}


def test_neural_wail_approaches_the_exact_apprenticeship_solution():
    """25 iterations of neural WAIL on a 3-state MDP from 40 demonstrations move the occupancy
    from the uniform policy's to within half that distance of the exact solution of Eq. (claim)
    on the demonstrations' measure (measured: 0.10 against 0.40); the slow test and the
    benchmark go further."""
    mdp, demos, rho_E = _loop_problem()
    lam, eps = 0.02, 0.05
    exact = wasserstein_apprenticeship(mdp, rho_E, fe.onehot_cost(mdp), lam)
    res = continuous.WAIL(entropy_weight=lam, epsilon=eps, **FAST_LOOP,
                          config=TINY).fit(mdp, demos, seed=0)
    start = _l1(mdp, np.full((3, 2), 0.5), exact.occupancy)
    assert _tail_l1(mdp, res, exact.occupancy) < 0.5 * start


def test_neural_gail_approaches_the_exact_gail_optimum():
    mdp, demos, rho_E = _loop_problem()
    lam = 0.02
    exact = gail_apprenticeship(mdp, rho_E, lam)
    res = continuous.GAIL(entropy_weight=lam, **FAST_LOOP, config=TINY).fit(mdp, demos, seed=0)
    start = _l1(mdp, np.full((3, 2), 0.5), exact.occupancy)
    assert _tail_l1(mdp, res, exact.occupancy) < 0.5 * start  # measured 0.06 against 0.33


@pytest.mark.slow
def test_neural_wail_and_gail_land_near_the_exact_optima():
    """Longer runs (40 iterations, trust region 0.02): measured 0.063 (WAIL) and 0.061 (GAIL)."""
    mdp, demos, rho_E = _loop_problem()
    lam, eps = 0.02, 0.05
    kw = {**FAST_LOOP, "steps": 40 * 256, "max_kl": 0.02}
    w = wasserstein_apprenticeship(mdp, rho_E, fe.onehot_cost(mdp), lam)
    res = continuous.WAIL(entropy_weight=lam, epsilon=eps, **kw, config=TINY).fit(mdp, demos)
    assert _tail_l1(mdp, res, w.occupancy) < 0.12
    g = gail_apprenticeship(mdp, rho_E, lam)
    res = continuous.GAIL(entropy_weight=lam, **kw, config=TINY).fit(mdp, demos)
    assert _tail_l1(mdp, res, g.occupancy) < 0.12


# ------------------------------------------------------------------ the interface


def test_fit_result_mirrors_the_tabular_learner_result():
    mdp, demos, _ = _loop_problem()
    res = continuous.WAIL(steps=2 * 256, config=TINY).fit(mdp, demos, seed=1)
    tab = wail_ref.WAIL(mode="exact", n_iterations=2).fit(mdp, fe.demonstrations_occupancy(demos, 3, 2))
    assert set(tab.info) >= {"wall_time_s", "env_samples", "iterations", "uses_model"}
    assert set(res.info) >= {"wall_time_s", "env_samples", "iterations", "uses_model"}
    assert res.info["env_samples"] == 512 and res.info["iterations"] == 2
    assert res.info["uses_model"] is False and len(res.info["metrics"]) == 2
    assert "wail/dual_objective" in res.info["metrics"][-1]
    pt = res.policy_table()
    assert pt.shape == tab.policy.shape and np.allclose(pt.sum(1), 1.0, atol=1e-12)
    # the reward callable on state-actions is the table, and is the reward network
    rt = res.reward_table()
    obs = np.eye(3, dtype=np.float32)[[0, 2, 1]]
    np.testing.assert_allclose(res.reward.state_actions(obs, np.array([1, 0, 1])), rt[[0, 2, 1], [1, 0, 1]],
                               rtol=1e-5)  # float32 network, batch-size-dependent rounding
    np.testing.assert_allclose(res.info["reward_tables"][-1], rt, rtol=1e-5)
    assert np.isfinite(res.reward.absorbing_value())
    gail = continuous.GAIL(steps=256, config=TINY).fit(mdp, demos, seed=1)
    assert np.all(gail.reward_table() > 0)  # -log D = softplus(-f) > 0


def test_fit_and_train_run_the_same_machinery(tmp_path):
    """``train`` (the CLI's path, files and all) with the config ``fit`` builds ends with
    bit-identical policy parameters."""
    from continuous.demos.dataset import save_demos

    mdp, demos, _ = _loop_problem()
    learner = continuous.WAIL(steps=2 * 256, config=TINY)
    res = learner.fit(mdp, demos, seed=3)
    cfg = learner.train_config(mdp, demos, seed=3)
    save_demos(demos, tmp_path / "d.npz")
    cfg = dataclasses.replace(cfg, demo_file=str(tmp_path / "d.npz"), out=str(tmp_path),
                              eval_episodes=2)
    train(cfg)
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    ck = torch.load(run_dir / "final_model.pt", weights_only=False)
    for k, v in res.policy.state_dict().items():
        assert torch.equal(v, ck["policy"][k]), k


def test_bc_matches_tabular_bc_on_visited_states():
    mdp, demos, _ = _loop_problem()
    res = continuous.BC(epochs=300, lr=3e-3).fit(mdp, demos, seed=0)
    assert res.reward is None and res.info["env_samples"] == 0
    counts = fe.demonstrations_occupancy(demos, 3, 2) * demos.observations.shape[0]
    tab = wail_ref.BC().fit(mdp, counts / counts.sum())
    seen = counts.sum(1) > 0
    np.testing.assert_allclose(res.policy_table()[seen], tab.policy[seen], atol=0.05)


def test_cli_takes_the_finite_task(tmp_path):
    from continuous.train import main

    main(["--env", "finite-garnet", "--steps", "256", "--n-envs", "2", "--steps-per-env", "64",
          "--vf-epochs", "1", "--eval-episodes", "2", "--out", str(tmp_path), "--no-progress"])
    (run_dir,) = tmp_path.iterdir()
    assert run_dir.name.startswith("finite-garnet__wail__d1__s0__")
    cfg = json.loads((run_dir / "config.json").read_text())["config"]
    assert cfg["gamma"] == 0.9 and cfg["standardize"] is False
    res = json.loads((run_dir / "results.json").read_text())
    assert res["normalized_score"] is not None


def test_bad_inputs_name_the_argument():
    mdp, demos, _ = _loop_problem()
    traj = wail_ref.sample_trajectories(mdp, np.full((3, 2), 0.5), 2, 5)
    with pytest.raises(ValueError, match=r"demonstrations: wail_ref\.Trajectories"):
        continuous.WAIL().fit(mdp, traj)
    with pytest.raises(ValueError, match="config: unknown TrainConfig fields"):
        continuous.WAIL(config={"n_env": 2}).fit(mdp, demos)
    with pytest.raises(ValueError, match="seed: expected an integer"):
        continuous.WAIL().fit(mdp, demos, seed=True)
    with pytest.raises(ValueError, match="env: expected"):
        continuous.WAIL().fit(3, demos)
    with pytest.raises(ValueError, match="entropy_weight"):
        continuous.WAIL(entropy_weight=-1.0).fit(mdp, demos)
    with pytest.raises(ValueError, match="reward: expected shape"):
        continuous.soft_rl(mdp, np.zeros((2, 2)), 0.1, steps=10)
    assert dataclasses.is_dataclass(continuous.WAIL) and TrainConfig(env='hopper').gamma == 0.99
