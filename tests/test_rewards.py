"""Learned rewards: the continuous WAIL loss equals wail_ref's tabular objective, GAIL's loss,
absorbing-state weights, and invariance of the policy update to the potential's constant."""

import copy

import numpy as np
import pytest
import torch
from scipy.spatial.distance import cdist
from scipy.special import expit

from continuous.demos.dataset import Demonstrations, subsample_demos
from continuous.envs import EnvSpec
from continuous.networks import GaussianPolicy, ValueNet
from continuous.rewards import (
    FeatureScaler,
    OccupancySamples,
    cost_feature_columns,
    cost_feature_groups,
    cost_shares,
    demo_samples,
    expert_diameter,
    gail_discriminator_loss,
    gail_reward,
    ground_cost,
    policy_rewards,
    reward_inputs,
    rollout_samples,
    wail_dual_objective,
)
from continuous.rl.rollout import RolloutBatch
from continuous.rl.trpo import compute_gae, flat_params, update_policy
from wail_ref import gridworld, occupancy_measure
from wail_ref.costs import euclidean_cost
from wail_ref.regularized import maximize_ot_dual, ot_dual_objective

torch.set_num_threads(1)
pytestmark = pytest.mark.filterwarnings("ignore:Converting a tensor with requires_grad")


class TableReward(torch.nn.Module):
    """r(x) = table[index of the key row equal to x] (a tabular reward as a 'network')."""

    def __init__(self, keys: torch.Tensor, values: torch.Tensor):
        super().__init__()
        self.keys = keys
        self.table = torch.nn.Parameter(values.clone().double())

    def forward(self, x):
        idx = torch.cdist(x.double(), self.keys.double()).argmin(1)
        return self.table[idx]


def _grid_problem(seed=0):
    mdp = gridworld(3, 3, slip=0.1, gamma=0.9)
    rng = np.random.default_rng(seed)
    pi = rng.dirichlet(np.ones(4), size=mdp.n_states)
    pi_e = rng.dirichlet(np.ones(4) * 0.3, size=mdp.n_states)
    a = occupancy_measure(mdp, pi).ravel()
    b = occupancy_measure(mdp, pi_e).ravel()
    feats = mdp.sa_features()
    return mdp, feats, a, b


def _samples(feats, w):
    return OccupancySamples(torch.as_tensor(feats, dtype=torch.float32),
                            torch.zeros(len(w), dtype=torch.bool), torch.as_tensor(w))


@pytest.mark.parametrize("regularization,eps", [("l2", 0.1), ("l2", 0.01), ("entropic", 0.5)])
def test_wail_loss_equals_tabular_objective_on_exact_occupancies(regularization, eps):
    _, feats, a, b = _grid_problem()
    rng = np.random.default_rng(1)
    r = rng.normal(size=len(a))
    scaler = FeatureScaler.identity(feats.shape[1])
    src, tgt = _samples(feats, a), _samples(feats, b)
    keys = reward_inputs(src.features, src.absorbing, scaler)
    net = TableReward(keys, torch.as_tensor(r))
    got = float(wail_dual_objective(net, src, tgt, scaler, eps, regularization))
    # route 2: wail_ref's tabular objective on the same measures and metric
    c = euclidean_cost(feats)
    tab = float(ot_dual_objective(torch.as_tensor(r), torch.as_tensor(r), torch.as_tensor(c),
                                  eps, regularization, torch.as_tensor(a), torch.as_tensor(b)))
    # route 3: the formula of Eq. (reg_ot) written out in numpy
    z = r[None, :] - r[:, None] - cdist(feats, feats)
    om = (-np.maximum(z, 0) ** 2 / (4 * eps) if regularization == "l2"
          else -eps * np.exp(z / eps))
    ref = b @ r - a @ r + a @ om @ b
    assert got == pytest.approx(tab, rel=1e-6, abs=1e-9)
    assert got == pytest.approx(ref, rel=1e-6, abs=1e-9)


def test_wail_loss_maximum_equals_tabular_maximum():
    _, feats, a, b = _grid_problem(seed=3)
    eps = 0.2
    scaler = FeatureScaler.identity(feats.shape[1])
    src, tgt = _samples(feats, a), _samples(feats, b)
    net = TableReward(reward_inputs(src.features, src.absorbing, scaler),
                      torch.zeros(len(a)))
    opt = torch.optim.LBFGS(net.parameters(), max_iter=500, tolerance_grad=1e-12,
                            tolerance_change=1e-14, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = -wail_dual_objective(net, src, tgt, scaler, eps)
        loss.backward()
        return loss

    for _ in range(5):
        opt.step(closure)
    got = float(wail_dual_objective(net, src, tgt, scaler, eps))
    ref = maximize_ot_dual(a, b, euclidean_cost(feats), eps).value
    assert got == pytest.approx(ref, rel=1e-5, abs=1e-7)


def test_minibatch_objective_is_unbiased():
    _, feats, a, b = _grid_problem(seed=4)
    eps = 0.1
    scaler = FeatureScaler.identity(feats.shape[1])
    src, tgt = _samples(feats, a), _samples(feats, b)
    r = torch.as_tensor(np.random.default_rng(0).normal(size=len(a)))
    net = TableReward(reward_inputs(src.features, src.absorbing, scaler), r)
    full = float(wail_dual_objective(net, src, tgt, scaler, eps))
    g = torch.Generator().manual_seed(0)
    vals = [float(wail_dual_objective(net, src.sample(64, g), tgt.sample(64, g), scaler, eps))
            for _ in range(300)]
    se = np.std(vals) / np.sqrt(len(vals))
    assert abs(np.mean(vals) - full) < 4 * se + 1e-9


def test_ground_cost_with_absorbing_states():
    x = OccupancySamples(torch.tensor([[0.0, 0.0], [0.0, 0.0]]), torch.tensor([False, True]),
                         torch.tensor([0.5, 0.5], dtype=torch.float64))
    y = OccupancySamples(torch.tensor([[3.0, 4.0], [0.0, 0.0]]), torch.tensor([False, True]),
                         torch.tensor([0.5, 0.5], dtype=torch.float64))
    c = ground_cost(x, y, FeatureScaler.identity(2), absorbing_cost=7.0)
    np.testing.assert_allclose(c.numpy(), [[5.0, 7.0], [7.0, 0.0]])


@pytest.mark.parametrize("truncate", [False, True])
def test_ground_cost_matmul_route_agrees_with_scipy_and_the_direct_route(truncate):
    """``route="matmul"`` (|x|^2 + |y|^2 - 2 x.y) gives the distances of scipy's cdist, as the
    direct route does, to 1e-10 at Humanoid's 365 features, absorbing rows and columns
    included; the direct route is exact on coinciding points, the matmul route near it."""
    rng = np.random.default_rng(0)
    fx, fy = rng.normal(size=(40, 365)), rng.normal(size=(30, 365))
    fy[0] = fx[0]  # one coinciding pair
    ax, ay = rng.random(40) < 0.2, rng.random(30) < 0.2
    ax[0] = ay[0] = False
    x = OccupancySamples(torch.as_tensor(fx), torch.as_tensor(ax), torch.full((40,), 1 / 40.0))
    y = OccupancySamples(torch.as_tensor(fy), torch.as_tensor(ay), torch.full((30,), 1 / 30.0))
    c_abs = 20.0
    want = np.minimum(cdist(fx, fy), 2 * c_abs) if truncate else cdist(fx, fy)
    want[ax[:, None] ^ ay[None, :]] = c_abs
    want[ax[:, None] & ay[None, :]] = 0.0
    sc = FeatureScaler.identity(365)
    direct = ground_cost(x, y, sc, c_abs, truncate, route="direct").numpy()
    matmul = ground_cost(x, y, sc, c_abs, truncate, route="matmul").numpy()
    np.testing.assert_allclose(direct, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(matmul, want, rtol=1e-10, atol=1e-6)
    assert direct[0, 0] == 0.0 and matmul[0, 0] < 1e-6
    with pytest.raises(ValueError, match="route must be one of direct, matmul; got 'mm'"):
        ground_cost(x, y, sc, c_abs, route="mm")


def test_cost_routes_of_the_config_are_the_ground_costs():
    from continuous.config import COST_ROUTES
    from continuous.rewards import _CDIST_MODES

    assert tuple(_CDIST_MODES) == COST_ROUTES


def test_wail_objective_with_a_precomputed_cost_is_the_same_number():
    rng = np.random.default_rng(2)
    x = OccupancySamples(torch.as_tensor(rng.normal(size=(20, 3))), torch.zeros(20, dtype=torch.bool),
                         torch.full((20,), 1 / 20.0, dtype=torch.float64))
    y = OccupancySamples(torch.as_tensor(rng.normal(size=(15, 3))), torch.zeros(15, dtype=torch.bool),
                         torch.full((15,), 1 / 15.0, dtype=torch.float64))
    net = torch.nn.Linear(4, 1).double()
    sc = FeatureScaler.identity(3)
    wrapped = lambda z: net(z.double()).squeeze(-1)  # noqa: E731
    a = wail_dual_objective(wrapped, x, y, sc, 0.1)
    b = wail_dual_objective(wrapped, x, y, sc, 0.1, cost=ground_cost(x, y, sc, 1.0))
    assert float(a) == float(b)
    with pytest.raises(ValueError, match=r"cost has shape \(15, 20\), expected \(20, 15\)"):
        wail_dual_objective(wrapped, x, y, sc, 0.1, cost=torch.zeros(15, 20))


def test_gail_loss_and_reward_closed_form():
    torch.manual_seed(0)
    feats = torch.randn(5, 3)
    w_s = torch.tensor([0.1, 0.2, 0.3, 0.4, 0.0], dtype=torch.float64)
    w_t = torch.tensor([0.2, 0.2, 0.2, 0.2, 0.2], dtype=torch.float64)
    no_abs = torch.zeros(5, dtype=torch.bool)
    src, tgt = OccupancySamples(feats, no_abs, w_s), OccupancySamples(feats, no_abs, w_t)
    disc = torch.nn.Linear(4, 1)
    net = lambda x: disc(x).squeeze(-1)  # noqa: E731
    scaler = FeatureScaler.identity(3)
    f = net(reward_inputs(feats, no_abs, scaler)).detach().double().numpy()
    d = expit(f)  # D = probability of "policy"
    ref = -(w_s.numpy() @ np.log(d)) - (w_t.numpy() @ np.log(1 - d))
    got = float(gail_discriminator_loss(net, src, tgt, scaler))
    assert got == pytest.approx(ref, rel=1e-6)
    np.testing.assert_allclose(gail_reward(torch.as_tensor(f)).numpy(), -np.log(d), rtol=1e-6)


SPEC = EnvSpec("Fake-v0", obs_dim=2, discrete=False, act_dim=1, action_low=(-1.0,),
               action_high=(1.0,), max_episode_steps=10)


def _batch(term_at=2, t_=5):
    rng = np.random.default_rng(0)
    terminated = np.zeros((t_, 1), bool)
    terminated[term_at, 0] = True
    step = np.array([[0], [1], [2], [0], [1]])[:t_]
    return RolloutBatch(
        obs=rng.normal(size=(t_, 1, 2)), actions=rng.uniform(-1, 1, size=(t_, 1, 1)),
        next_obs=rng.normal(size=(t_, 1, 2)), rewards=np.ones((t_, 1)), terminated=terminated,
        truncated=np.zeros((t_, 1), bool), episode_step=step, episode_returns=(3.0,),
        episode_lengths=(3,),
    )


def test_rollout_samples_absorbing_weights():
    # an episode that terminated after 3 of 10 steps would have spent 7 steps absorbed
    s = rollout_samples(_batch(), SPEC)
    assert s.absorbing.tolist() == [False] * 5 + [True]
    np.testing.assert_allclose(s.weights.numpy(), np.array([1, 1, 1, 1, 1, 7]) / 12)
    assert float(s.features[-1].abs().sum()) == 0.0
    s0 = rollout_samples(_batch(), SPEC, use_absorbing=False)
    np.testing.assert_allclose(s0.weights.numpy(), np.full(5, 0.2))


def test_dual_objective_invariant_to_reward_constant():
    _, feats, a, b = _grid_problem(seed=5)
    scaler = FeatureScaler.identity(feats.shape[1])
    src, tgt = _samples(feats, a), _samples(feats, b)
    r = torch.as_tensor(np.random.default_rng(2).normal(size=len(a)))
    keys = reward_inputs(src.features, src.absorbing, scaler)
    v0 = float(wail_dual_objective(TableReward(keys, r), src, tgt, scaler, 0.1))
    v1 = float(wail_dual_objective(TableReward(keys, r + 123.0), src, tgt, scaler, 0.1))
    assert v0 == pytest.approx(v1, rel=1e-9, abs=1e-9)


def test_policy_rewards_shift_and_absorbing_value():
    batch = _batch()

    def r_fn(feat, absorbing):
        return np.where(absorbing.numpy(), -2.0, feat[:, 0].numpy())

    def r_fn_c(feat, absorbing):
        return r_fn(feat, absorbing) + 5.0

    gamma = 0.9
    r0, tv0 = policy_rewards(r_fn, batch, SPEC, gamma)
    r1, tv1 = policy_rewards(r_fn_c, batch, SPEC, gamma)
    np.testing.assert_allclose(r0[:, 0], batch.obs[:, 0, 0], rtol=1e-6)
    np.testing.assert_allclose(tv0, -2.0 / (1 - gamma))
    np.testing.assert_allclose(r1 - r0, 5.0, rtol=1e-6)
    np.testing.assert_allclose(tv1 - tv0, 5.0 / (1 - gamma), rtol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_gae_invariant_to_reward_constant_only_with_absorbing_states(seed):
    rng = np.random.default_rng(seed)
    t_, n_, gamma, lam, c = 30, 3, 0.95, 0.9, 2.5
    r = rng.normal(size=(t_, n_))
    v = rng.normal(size=(t_, n_))
    nv = rng.normal(size=(t_, n_))
    term = rng.random((t_, n_)) < 0.1
    trunc = (~term) & (rng.random((t_, n_)) < 0.05)
    dones = (term | trunc).astype(float)
    r_abs = -1.3
    shift = c / (1 - gamma)  # the value function of r + c is V + c / (1 - gamma)

    def adv(rew, vals, nvals, tv):
        return compute_gae(rew, vals, np.where(term, tv, nvals), dones, gamma, lam)[0]

    a0 = adv(r, v, nv, r_abs / (1 - gamma))
    a1 = adv(r + c, v + shift, nv + shift, (r_abs + c) / (1 - gamma))
    np.testing.assert_allclose(a1, a0, atol=1e-10)
    # terminal value 0 (no absorbing state): the constant changes the advantages of every step
    # that precedes a termination, i.e. it pays the agent to survive (c > 0) or to fall (c < 0)
    b0 = adv(r, v, nv, 0.0)
    b1 = adv(r + c, v + shift, nv + shift, 0.0)
    assert np.abs(b1 - b0).max() > 1.0


def test_trpo_update_invariant_to_reward_constant_with_absorbing_states():
    """Same data, rewards r vs r + c, values V vs V + c/(1-gamma): identical policy step."""
    torch.manual_seed(0)
    gamma, c = 0.9, 3.0
    b = _batch(t_=5)
    rng = np.random.default_rng(0)
    r = rng.normal(size=(5, 1))
    r_abs = -0.7

    def run(shift_c, absorbing):
        torch.manual_seed(1)
        pi = GaussianPolicy(2, 1)
        vn = ValueNet(2)
        if shift_c:
            with torch.no_grad():
                vn.net[-1].bias.add_(shift_c / (1 - gamma))
        opt = torch.optim.Adam(vn.parameters(), lr=1e-3)
        tv = (r_abs + shift_c) / (1 - gamma) if absorbing else 0.0
        update_policy(pi, vn, opt, b, r + shift_c, tv, gamma=gamma, lam=0.95, max_kl=0.01,
                      vf_epochs=0)
        return flat_params(pi)

    torch.testing.assert_close(run(c, True), run(0.0, True), rtol=1e-5, atol=1e-6)
    assert not torch.allclose(run(c, False), run(0.0, False), atol=1e-4)


def test_occupancy_samples_validation():
    with pytest.raises(ValueError, match="sum to 1"):
        OccupancySamples(torch.zeros(2, 1), torch.zeros(2, dtype=torch.bool),
                         torch.tensor([0.2, 0.2], dtype=torch.float64))
    with pytest.raises(ValueError, match="must be"):
        OccupancySamples(torch.zeros(2, 1), torch.zeros(3, dtype=torch.bool),
                         torch.tensor([0.5, 0.5], dtype=torch.float64))


def test_feature_scaler_uses_real_expert_samples_only():
    s = OccupancySamples(torch.tensor([[1.0], [3.0], [0.0]]), torch.tensor([False, False, True]),
                         torch.tensor([0.25, 0.25, 0.5], dtype=torch.float64))
    sc = FeatureScaler.from_samples(s)
    assert float(sc.mean) == pytest.approx(2.0)
    assert float(sc.std) == pytest.approx(1.0)
    _ = copy.deepcopy(sc)


# ------------------------------------------------------------------ feature scaling (metric)
def _old_expert_only_scaler(samples):
    """The rule before the fix, as a negative control: expert std floored at 1e-3."""
    real = ~samples.absorbing
    x = samples.features[real].double()
    return FeatureScaler(x.mean(0).float(), x.std(0, correction=0).clamp_min(1e-3).float())


def test_scaler_does_not_magnify_constant_or_unused_features():
    """A feature constant in the demos gets the reference spread as its scale (numpy route),
    a feature constant everywhere gets scale 1; the others keep the larger of the two stds."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 3))
    x[:, 1] = 0.7  # constant in the demos (an unused one-hot action, a fixed target)
    x[:, 2] *= 5.0
    ref = rng.normal(size=(500, 3)) * np.array([0.1, 0.4, 1.0])
    ref[:, 0] *= 0.0
    ref[:, 0] += 3.0  # constant under random actions too -> scale 1 only if the expert is too
    samples = OccupancySamples(torch.as_tensor(x, dtype=torch.float32),
                               torch.zeros(200, dtype=torch.bool),
                               torch.full((200,), 1 / 200, dtype=torch.float64))
    sc = FeatureScaler.from_samples(samples, torch.as_tensor(ref))
    want = np.maximum(x.std(0), ref.std(0))
    np.testing.assert_allclose(sc.std.numpy(), want, rtol=1e-5)
    both_const = FeatureScaler.from_samples(
        OccupancySamples(torch.ones(10, 1), torch.zeros(10, dtype=torch.bool),
                         torch.full((10,), 0.1, dtype=torch.float64)), torch.ones(5, 1) * 2)
    assert float(both_const.std[0]) == 1.0
    # a policy sample that moves the demo-constant feature by 0.4 is 1 unit away, not 400
    y = torch.as_tensor(x[:1] + np.array([[0.0, 0.4, 0.0]]), dtype=torch.float32)
    d = float(torch.linalg.norm(sc(y) - sc(torch.as_tensor(x[:1], dtype=torch.float32))))
    assert d == pytest.approx(0.4 / ref[:, 1].std(), rel=1e-5)


def _metric_sample(env, scaler_fn, truncate, seed=0):
    from continuous.demos.files import load_demos, shipped_demos_path
    from continuous.envs import env_spec
    from continuous.rewards import (
        demo_samples,
        expert_diameter,
        ground_cost,
        random_reference_features,
    )

    spec = env_spec(env)
    ex = demo_samples(load_demos(shipped_demos_path(env), spec, 1), spec, True)
    ref = random_reference_features(spec, 2000, seed)
    sc = scaler_fn(ex, ref)
    c_abs = expert_diameter(ex, sc)
    g = torch.Generator().manual_seed(seed)
    real_e = ex.features[~ex.absorbing]
    pts = torch.cat([real_e[torch.randperm(len(real_e), generator=g)[:60]],
                     ref[torch.randperm(len(ref), generator=g)[:60]]])  # "policy" samples
    abs_flag = torch.cat([torch.zeros(len(pts), dtype=torch.bool), torch.ones(1, dtype=torch.bool)])
    pts = torch.cat([pts, torch.zeros(1, pts.shape[1])])
    s = OccupancySamples(pts, abs_flag, torch.full((len(pts),), 1 / len(pts), dtype=torch.float64))
    return ground_cost(s, s, sc, c_abs, truncate=truncate).numpy()


@pytest.mark.parametrize("env", ["mountaincar", "reacher", "hopper"])
def test_training_ground_cost_is_a_metric_with_absorbing_state(env):
    """check_metric on the cost training uses (expert and random-action samples plus the
    absorbing point): no triangle violation. The old scaling without truncation violates it
    on MountainCar and Reacher (the check can fail)."""
    from wail_ref.costs import check_metric

    new = _metric_sample(env, lambda ex, ref: FeatureScaler.from_samples(ex, ref), True)
    rep = check_metric(new, "ground cost", atol=1e-9)
    assert rep.n_violations == 0, rep
    if env != "hopper":
        old = _metric_sample(env, lambda ex, ref: _old_expert_only_scaler(ex), False)
        assert check_metric(old, "old ground cost", atol=1e-9).n_violations > 0


def test_reacher_other_expert_episodes_are_near_the_demo_after_scaling():
    """Reacher, 1 demo: the target is constant within an episode. Other episodes of the same
    expert sit within about one expert diameter of the demo under the new scaling (median of
    nearest distances <= 2 diameters), against ~24 diameters (237 vs 10.1) under the old."""
    from continuous.demos.files import load_demos, shipped_demos_path
    from continuous.envs import env_spec
    from continuous.rewards import (
        demo_samples,
        expert_diameter,
        random_reference_features,
        sa_features,
    )

    spec = env_spec("reacher")
    d_all = load_demos(shipped_demos_path("reacher"), spec, None)
    d1 = load_demos(shipped_demos_path("reacher"), spec, 1)
    ex = demo_samples(d1, spec, True)
    n1 = d1.observations.shape[0]
    other = sa_features(d_all.observations[n1:], d_all.actions[n1:], spec)
    ratios = {}
    for name, sc in (("new", FeatureScaler.from_samples(ex, random_reference_features(spec))),
                     ("old", _old_expert_only_scaler(ex))):
        near = torch.cdist(sc(other).double(), sc(ex.features[~ex.absorbing]).double()).min(1)
        ratios[name] = float(near.values.median()) / expert_diameter(ex, sc)
    assert ratios["new"] <= 2.0, ratios
    assert ratios["old"] > 10.0, ratios


# ------------------------------------------------------------ subsampled expert occupancy
SPEC100 = EnvSpec("Fake-v0", obs_dim=2, discrete=False, act_dim=1, action_low=(-1.0,),
                  action_high=(1.0,), max_episode_steps=100)


def _fake_demos(lengths=(37, 100, 5, 64), terminated=(True, False, True, True)):
    rng = np.random.default_rng(0)
    n, length = len(lengths), sum(lengths)
    return Demonstrations(
        rng.normal(size=(length, 2)).astype(np.float32),
        rng.uniform(-1, 1, size=(length, 1)).astype(np.float32),
        np.ones(length, np.float32), np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        np.array(terminated), rng.normal(size=(n, 2)).astype(np.float32), "Fake-v0")


def test_demo_samples_k1_subsample_is_identical():
    d = _fake_demos()
    sub = subsample_demos(d, 1, seed=0)
    full, same = demo_samples(d, SPEC100), demo_samples(d, SPEC100, True, sub.rows, sub.weights)
    for name in ("features", "absorbing", "weights"):
        assert torch.equal(getattr(full, name), getattr(same, name)), name


@pytest.mark.parametrize("k", [3, 10, 20])
def test_subsampled_occupancy_keeps_real_vs_absorbing_mass(k):
    """Unnormalised, the absorbing samples keep the weights H - T_j of the full trajectories
    and the real mass of trajectory j is within k_j of T_j (the rounding of T_j / k): so the
    normalised absorbing mass matches the full occupancy's to that rounding."""
    d = _fake_demos()
    sub = subsample_demos(d, k, seed=1)
    full = demo_samples(d, SPEC100)
    part = demo_samples(d, SPEC100, True, sub.rows, sub.weights)
    assert int((~part.absorbing).sum()) == sub.rows.size < int((~full.absorbing).sum())
    h, t = SPEC100.max_episode_steps, d.lengths
    abs_w = (h - t)[d.terminated]  # 63, 95, 36
    real_full, real_part = t.sum(), sub.weights.sum()
    k_j = np.minimum(k, t)
    assert abs(real_part - real_full) < k_j.sum()
    # weights relative to the absorbing samples: real pair k_j, absorbing H - T_j
    w = part.weights.numpy()
    scale = (real_part + abs_w.sum())
    np.testing.assert_allclose(w[part.absorbing.numpy()] * scale, abs_w, rtol=1e-12)
    np.testing.assert_allclose(w[~part.absorbing.numpy()] * scale, sub.weights, rtol=1e-12)
    m_full = float(full.weights[full.absorbing].sum())
    m_part = float(part.weights[part.absorbing].sum())
    assert m_full == pytest.approx(abs_w.sum() / (real_full + abs_w.sum()), rel=1e-12)
    lo = abs_w.sum() / (real_full + k_j.sum() + abs_w.sum())
    hi = abs_w.sum() / (real_full - k_j.sum() + abs_w.sum())
    assert lo < m_part < hi
    # the scaler sees the kept pairs only
    sc = FeatureScaler.from_samples(part)
    x = d.observations[sub.rows]
    np.testing.assert_allclose(sc.mean.numpy()[:2], np.average(x, 0, sub.weights), rtol=1e-5)


def test_demo_samples_rows_validation():
    d = _fake_demos()
    with pytest.raises(ValueError, match="weights given without rows"):
        demo_samples(d, SPEC100, weights=np.ones(3))
    with pytest.raises(ValueError, match="weights must be"):
        demo_samples(d, SPEC100, rows=np.arange(3), weights=np.ones(4))
    with pytest.raises(ValueError, match="rows must be"):
        demo_samples(d, SPEC100, rows=np.zeros(0, dtype=np.int64))


def test_reward_inputs_absorbing_flag_places_the_absorbing_input():
    """The absorbing row is [0, phi]; the default phi = 1 gives DAC's indicator, bit for bit
    the same as the unscaled flag; phi = c puts the absorbing input at input distance c from
    the expert's centroid (a real input with z = 0), which is its ground cost to every real
    point (checked against ground_cost)."""
    torch.manual_seed(0)
    feats = torch.randn(5, 3) * 4 + 2
    absorbing = torch.tensor([False, False, True, False, True])
    base = FeatureScaler(feats.mean(0), feats.std(0))
    x = reward_inputs(feats, absorbing, base)
    z = (feats - feats.mean(0)) / feats.std(0)
    assert torch.equal(x[:, :3], z * (~absorbing)[:, None].float())
    assert torch.equal(x[:, 3], absorbing.float())
    c = 7.5
    scaled = FeatureScaler(base.mean, base.std, absorbing_flag=c)
    xc = reward_inputs(feats, absorbing, scaled)
    assert torch.equal(xc[~absorbing], x[~absorbing])
    centroid = reward_inputs(base.mean[None], torch.zeros(1, dtype=torch.bool), scaled)
    d_in = torch.cdist(xc[absorbing].double(), centroid.double())
    s = OccupancySamples(feats, absorbing, torch.full((5,), 0.2, dtype=torch.float64))
    d_cost = ground_cost(s, s, scaled, absorbing_cost=c)[absorbing][:, ~absorbing]
    assert torch.allclose(d_in, torch.full_like(d_in, c))
    assert torch.allclose(d_cost, torch.full_like(d_cost, c))


def test_feature_scaler_state_round_trip_and_old_files():
    sc = FeatureScaler(torch.tensor([1.0, 2.0]), torch.tensor([3.0, 4.0]), absorbing_flag=5.0)
    back = FeatureScaler.from_state(sc.state_dict())
    assert torch.equal(back.mean, sc.mean) and torch.equal(back.std, sc.std)
    assert back.absorbing_flag == 5.0
    # final_model.pt files written before absorbing_flag existed hold mean and std only
    old = FeatureScaler.from_state({"mean": sc.mean, "std": sc.std})
    assert old.absorbing_flag == 1.0


ANT = EnvSpec("Ant-v5", obs_dim=105, discrete=False, act_dim=8, action_low=(-1.0,) * 8,
              action_high=(1.0,) * 8, max_episode_steps=1000)


def test_cost_feature_columns_and_groups_of_a_selection():
    """Ant's qpos + qvel selection keeps observation columns 0..26 and the 8 action columns
    105..112; the groups list the kept blocks in the scaler's output order, then the actions;
    "" keeps everything (no columns); a task without groups is one observation block."""
    assert cost_feature_columns(ANT, "") is None
    np.testing.assert_array_equal(cost_feature_columns(ANT, "qvel,qpos"),
                                  np.r_[np.arange(27), np.arange(105, 113)])
    np.testing.assert_array_equal(cost_feature_columns(ANT, "cfrc_ext"), np.arange(27, 113))
    assert cost_feature_groups(ANT, "") == (("qpos", 13), ("qvel", 14), ("cfrc_ext", 78),
                                            ("actions", 8))
    assert cost_feature_groups(ANT, "cfrc_ext,qpos") == (("qpos", 13), ("cfrc_ext", 78),
                                                         ("actions", 8))
    assert cost_feature_groups(SPEC, "") == (("observation", 2), ("actions", 1))
    with pytest.raises(ValueError, match="cost_obs_groups: unknown group 'qacc'"):
        cost_feature_columns(ANT, "qacc")


def test_scaler_columns_select_what_the_cost_and_the_reward_net_see():
    """With columns C the scaler gives the full map's columns C, bit for bit; the reward input
    is (B, |C| + 1); the ground cost and the expert diameter are the Euclidean ones on those
    coordinates; the state round trip keeps C and files without columns see every feature."""
    torch.manual_seed(0)
    feats = torch.randn(6, 5) * 3 + 1
    absorbing = torch.tensor([False, True, False, False, True, False])
    full = FeatureScaler(feats.mean(0), feats.std(0))
    cols = np.array([0, 3, 4])
    sel = full.with_columns(cols)
    assert sel.feature_dim == 3 and full.feature_dim == 5
    assert torch.equal(sel(feats), full(feats)[:, cols])
    x = reward_inputs(feats, absorbing, sel)
    assert x.shape == (6, 4)
    assert torch.equal(x[:, :3], full(feats)[:, cols] * (~absorbing)[:, None].float())
    s = OccupancySamples(feats, absorbing, torch.full((6,), 1 / 6, dtype=torch.float64))
    c = ground_cost(s, s, sel, absorbing_cost=100.0).numpy()
    z = full(feats.double())[:, cols].numpy()
    real = ~absorbing.numpy()
    np.testing.assert_allclose(c[np.ix_(real, real)], cdist(z[real], z[real]), atol=1e-12)
    assert expert_diameter(s, sel) == pytest.approx(cdist(z[real], z[real]).max(), rel=1e-6)
    back = FeatureScaler.from_state(sel.state_dict())
    assert torch.equal(back.columns, sel.columns) and back.feature_dim == 3
    assert "columns" not in full.state_dict()  # default files unchanged
    assert FeatureScaler.from_state(full.state_dict()).columns is None
    for bad in ([], [3, 0], [0, 5], [[0, 1]]):
        with pytest.raises(ValueError, match="columns must be a non-empty increasing"):
            full.with_columns(bad)


def test_cost_shares_sum_to_one_and_match_a_hand_computation():
    """On 3 policy and 2 expert samples (one absorbing on each side, left out) of 3 features
    split into groups (2, 1): each share is the group's sum over pairs of squared scaled
    differences over the total, computed by loops; with columns the shares are over the kept
    coordinates. No real sample on a side gives None."""
    xf = torch.tensor([[1.0, 2.0, 0.5], [0.0, 0.0, 0.0], [-1.0, 4.0, 2.0], [3.0, -2.0, 1.0]])
    yf = torch.tensor([[0.5, 1.0, -1.0], [2.0, 0.0, 3.0], [0.0, 0.0, 0.0]])
    xa = torch.tensor([False, True, False, False])
    ya = torch.tensor([False, False, True])
    x = OccupancySamples(xf, xa, torch.full((4,), 0.25, dtype=torch.float64))
    y = OccupancySamples(yf, ya, torch.full((3,), 1 / 3, dtype=torch.float64))
    sc = FeatureScaler(torch.tensor([0.5, 1.0, -0.5]), torch.tensor([2.0, 0.5, 4.0]))

    def by_hand(scaler, groups):
        zx = [(r - scaler.mean.double()) / scaler.std.double() for r, a in zip(xf.double(), xa, strict=True)
              if not a]
        zy = [(r - scaler.mean.double()) / scaler.std.double() for r, a in zip(yf.double(), ya, strict=True)
              if not a]
        cols = list(range(3)) if scaler.columns is None else scaler.columns.tolist()
        per = [sum(float(a[k] - b[k]) ** 2 for a in zx for b in zy) for k in cols]
        out, start = {}, 0
        for name, n in groups:
            out[f"cost_share/{name}"] = sum(per[start:start + n]) / sum(per)
            start += n
        return out

    groups = (("qpos", 2), ("actions", 1))
    got = cost_shares(x, y, sc, groups)
    assert got == pytest.approx(by_hand(sc, groups), rel=1e-12)
    assert sum(got.values()) == pytest.approx(1.0, rel=1e-12)
    sel = sc.with_columns([1, 2])
    got = cost_shares(x, y, sel, (("qvel", 1), ("actions", 1)))
    assert got == pytest.approx(by_hand(sel, (("qvel", 1), ("actions", 1))), rel=1e-12)
    assert sum(got.values()) == pytest.approx(1.0, rel=1e-12)
    only_abs = OccupancySamples(xf[1:2], xa[1:2], torch.ones(1, dtype=torch.float64))
    assert cost_shares(only_abs, y, sc, groups) == {"cost_share/qpos": None,
                                                   "cost_share/actions": None}
    with pytest.raises(ValueError, match="groups cover 2 features, the scaler gives 3"):
        cost_shares(x, y, sc, (("qpos", 1), ("actions", 1)))
