"""Bad input to the public functions of ``wail_ref``: one table, one clear error per case.

Every row of :data:`CASES` is ``(id, callable, kwargs, exception type, regex)``: the call must
raise that type with a message that matches the regex, and the regex must start with the name
of the argument at fault (``^name:`` or ``^name, other:``), which :func:`test_regex_names_an_argument`
checks against the callable's signature. The table covers every case of the list
"Library: silent garbage and obscure errors" (ids ``lib-...``) plus the neighbouring cases that
share their validation helper, and the sizes that used to end in numpy's or scipy's
``MemoryError`` (sampling trajectories and restart chains, the tabular learners' rollouts, KL
schedules, the gridworld's cell arrays, a sparse P's conversion and row sums).

The memory guards are tested at a fixed limit of 1 GiB (``WAIL_REF_MEMORY_LIMIT``), so that
a row means the same on every machine (the default limit is half the machine's RAM: on a 24 GiB
machine ``gridworld(3000, 3000)``, ~7.5 GiB, fits and runs for two minutes). Their estimates
are checked against the traced peak allocation in :func:`test_memory_estimates_bound_the_peak`.
"""

from __future__ import annotations

import inspect
import re
import tracemalloc

import numpy as np
import pytest
import scipy.sparse as sp

import wail_ref as w
import wail_ref.convergence
import wail_ref.costs
import wail_ref.mdp
import wail_ref.occupancy
from wail_ref import _validation
from wail_ref.algorithms import GAIL, WAIL
from wail_ref.occupancy import Trajectories
from wail_ref.regularized import maximize_ot_dual

MEMORY_LIMIT = "1GiB"

MDP = w.garnet(3, 2, 2, seed=0)
UNIFORM = np.full((3, 2), 0.5)
RHO = w.occupancy_measure(MDP, UNIFORM)
RHO_E = w.occupancy_measure(MDP, np.tile([[0.9, 0.1]], (3, 1)))
D = w.euclidean_cost(MDP.sa_features())
D_NAN = D.copy()
D_NAN[0, :] = np.nan  # a NaN row used to read as "no violation" (0.0)
D_NEG = D.copy()
D_NEG[0, 1] = -1.0
N_BIG = 15_000  # wasserstein at n = 15000: ~6.7 GiB (POT's network simplex)
P_BIG = np.full(N_BIG, 1.0 / N_BIG)
SPARSE_MDP = w.garnet(12_000, 4, 2, sparse=True)  # dense copy: 4.6 GB
DEMOS = w.sample_trajectories(MDP, UNIFORM, 2, 3, seed=0)
GARNET_50 = w.garnet(50, 4, 3, seed=0)
UNIFORM_50 = np.full((50, 4), 0.25)


def _dense_P(P: sp.sparray) -> np.ndarray:
    """``FiniteMDP(P, ...).dense_P()``: the error names the MDP's argument ``P``."""
    S = P.shape[1]
    return w.FiniteMDP(P, np.full(S, 1.0 / S), 0.9).dense_P()


def _wail_fit(n_rollouts: int, horizon: int = 50):
    """``WAIL(n_rollouts=..., horizon=...).fit(MDP, DEMOS)``: the error names the fields."""
    return WAIL(n_rollouts=n_rollouts, horizon=horizon).fit(MDP, DEMOS)


def _gail_fit(n_rollouts: int, horizon: int = 50):
    """``GAIL(n_rollouts=..., horizon=...).fit(MDP, DEMOS)``: the error names the fields."""
    return GAIL(n_rollouts=n_rollouts, horizon=horizon).fit(MDP, DEMOS)


CASES = [
    # --- policy_from_occupancy(zero_tol)
    ("lib-zero_tol-negative", w.policy_from_occupancy, {"rho": RHO, "zero_tol": -1.0},
     ValueError, r"^zero_tol: must be finite and >= 0, got -1\.0"),
    ("lib-zero_tol-string", w.policy_from_occupancy, {"rho": RHO, "zero_tol": "x"},
     ValueError, r"^zero_tol: expected a number, got 'x' of type str"),
    # --- visit_frequencies(states, actions, n_states, n_actions)
    ("lib-visit-action-out-of-range", w.visit_frequencies,
     {"states": [0, 0], "actions": [5, 1], "n_states": 4, "n_actions": 2},
     ValueError, r"^actions: indices must be in \[0, 2\), found 5 at position \(0,\)"),
    ("lib-visit-state-out-of-range", w.visit_frequencies,
     {"states": [0, 4], "actions": [0, 1], "n_states": 4, "n_actions": 2},
     ValueError, r"^states: indices must be in \[0, 4\), found 4"),
    ("lib-visit-negative", w.visit_frequencies,
     {"states": [-1, 0], "actions": [0, 1], "n_states": 4, "n_actions": 2},
     ValueError, r"^states: indices must be in \[0, 4\), found -1"),
    ("lib-visit-float", w.visit_frequencies,
     {"states": [0.0, 1.0], "actions": [0, 1], "n_states": 4, "n_actions": 2},
     ValueError, r"^states: expected integer indices, got dtype float64"),
    ("lib-visit-n_states-string", w.visit_frequencies,
     {"states": [0, 0], "actions": [0, 1], "n_states": "x", "n_actions": 2},
     ValueError, r"^n_states: expected an integer, got 'x'"),
    ("visit-shapes", w.visit_frequencies,
     {"states": np.zeros((2, 3), int), "actions": np.zeros((3, 2), int), "n_states": 4,
      "n_actions": 2},
     ValueError, r"^states/actions: need equal non-empty shapes, got \(2, 3\) and \(3, 2\)"),
    ("trajectories-float-states", Trajectories,
     {"states": np.zeros((2, 4)), "actions": np.zeros((2, 3), int)},
     ValueError, r"^states: expected integer indices, got dtype float64"),
    # --- lipschitz_violation(reward, cost)
    ("lib-lipschitz-nan-cost", w.lipschitz_violation, {"reward": RHO, "cost": D_NAN},
     ValueError, r"^cost: contains NaN or inf \(first at index \(0, 0\)"),
    ("lib-lipschitz-negative-cost", w.lipschitz_violation, {"reward": RHO, "cost": D_NEG},
     ValueError, r"^cost: entries must be non-negative, found -1 at index \(0, 1\)"),
    ("lipschitz-nan-reward", w.lipschitz_violation, {"reward": [np.nan] * 6, "cost": D},
     ValueError, r"^reward: contains NaN or inf"),
    # --- temperature_for(entropy_weight, gamma)
    ("lib-temperature-gamma-2", w.temperature_for, {"entropy_weight": 0.1, "gamma": 2.0},
     ValueError, r"^gamma: must lie in the open interval \(0, 1\), got 2\.0"),
    ("lib-temperature-gamma-1", w.temperature_for, {"entropy_weight": 0.1, "gamma": 1.0},
     ValueError, r"^gamma: must lie in the open interval \(0, 1\), got 1\.0"),
    ("lib-temperature-gamma-string", w.temperature_for,
     {"entropy_weight": 0.1, "gamma": "abc"},
     ValueError, r"^gamma: expected a number in \(0, 1\), got 'abc' of type str"),
    ("temperature-lambda-string", w.temperature_for, {"entropy_weight": "0.1", "gamma": 0.9},
     ValueError, r"^entropy_weight: expected a number, got '0\.1' of type str"),
    # --- overflow: values leave float64
    ("lib-value-iteration-overflow", w.value_iteration,
     {"mdp": MDP, "reward": np.full((3, 2), 1e308)},
     ValueError, r"^reward: the values after sweep \d+ are not finite in float64: max \|reward\| "
     r"= 1e\+308"),
    ("value-iteration-negative-overflow", w.value_iteration,
     {"mdp": MDP, "reward": np.full((3, 2), -1e308)},
     ValueError, r"^reward: the values after sweep \d+ are not finite"),
    ("soft-value-iteration-overflow", w.soft_value_iteration,
     {"mdp": MDP, "reward": np.full((3, 2), 1e308), "temperature": 1.0},
     ValueError, r"^reward, temperature: the soft values of the policy are not finite"),
    ("soft-value-iteration-sweeps-overflow", w.soft_value_iteration,
     {"mdp": MDP, "reward": np.full((3, 2), 1e308), "temperature": 1.0,
      "method": "value_iteration"},
     ValueError, r"^reward, temperature: the soft values after sweep \d+ are not finite"),
    ("soft-value-iteration-tiny-temperature", w.soft_value_iteration,
     {"mdp": MDP, "reward": None, "temperature": 1e-320},
     ValueError, r"^reward, temperature: the soft values of step 1 are not finite"),
    ("policy-evaluation-overflow", w.policy_evaluation,
     {"mdp": MDP, "policy": UNIFORM, "reward": np.full((3, 2), 1e308)},
     ValueError, r"^reward: the values of the policy are not finite"),
    ("lib-ot-dual-epsilon-underflow", maximize_ot_dual,
     {"source": RHO, "target": RHO_E, "cost": D, "epsilon": 1e-300,
      "regularization": "entropic"},
     ValueError, r"^epsilon: 1e-300 is below the float64 floor of the entropic penalty"),
    # --- seeds
    ("lib-garnet-seed-string", w.garnet,
     {"n_states": 3, "n_actions": 2, "branching": 2, "seed": "abc"},
     ValueError, r"^seed: expected a non-negative integer, None or a numpy\.random\.Generator "
     r"or SeedSequence, got 'abc' of type str"),
    ("lib-garnet-seed-negative", w.garnet,
     {"n_states": 3, "n_actions": 2, "branching": 2, "seed": -1},
     ValueError, r"^seed: must be a non-negative integer, got -1"),
    ("garnet-seed-float", w.garnet,
     {"n_states": 3, "n_actions": 2, "branching": 2, "seed": 1.5},
     ValueError, r"^seed: expected a non-negative integer.*got 1\.5 of type float"),
    ("lib-sample-trajectories-seed-string", w.sample_trajectories,
     {"mdp": MDP, "policy": UNIFORM, "n_trajectories": 2, "horizon": 3, "seed": "abc"},
     ValueError, r"^seed: expected a non-negative integer, None or a numpy\.random\.Generator"),
    ("sample-restart-chain-seed-negative", w.sample_restart_chain,
     {"mdp": MDP, "policy": UNIFORM, "n_steps": 3, "seed": -5},
     ValueError, r"^seed: must be a non-negative integer, got -5"),
    ("fit-seed-negative", WAIL().fit, {"mdp": MDP, "demonstrations": DEMOS, "seed": -1},
     ValueError, r"^seed: must be a non-negative integer, got -1"),
    ("fit-seed-generator", WAIL().fit,
     {"mdp": MDP, "demonstrations": DEMOS, "seed": np.random.default_rng(0)},
     ValueError, r"^seed: expected a non-negative integer, got Generator"),
    # --- cvxpy solver and entropy weight
    ("lib-apprenticeship-unknown-solver", w.wasserstein_apprenticeship,
     {"mdp": MDP, "rho_E": RHO_E, "cost": D, "entropy_weight": 0.1, "solver": "FOO"},
     ValueError, r"^solver: 'FOO' is not an installed cvxpy solver; installed: .*CLARABEL"),
    ("apprenticeship-solver-without-exp-cones", w.gail_apprenticeship,
     {"mdp": MDP, "rho_E": RHO_E, "entropy_weight": 0.1, "solver": "OSQP"},
     ValueError, r"^solver: cvxpy's 'OSQP' cannot solve gail_apprenticeship, an "
     r"exponential-cone program"),
    ("lib-apprenticeship-huge-entropy-weight", w.wasserstein_apprenticeship,
     {"mdp": MDP, "rho_E": RHO_E, "cost": D, "entropy_weight": 1e12},
     ValueError, r"^entropy_weight: wasserstein_apprenticeship failed numerically.*"
     r"entropy_weight = 1e\+12 gives the entropy term the coefficient"),
    # --- real arrays and real numbers
    ("lib-complex-P", w.FiniteMDP,
     {"P": MDP.P.astype(complex), "mu0": MDP.mu0, "gamma": 0.9},
     ValueError, r"^P: complex values are not allowed"),
    ("complex-sparse-P", w.FiniteMDP,
     {"P": sp.csr_array(MDP.P.reshape(6, 3).astype(complex)), "mu0": MDP.mu0, "gamma": 0.9},
     ValueError, r"^P: expected a real sparse matrix, got dtype complex128"),
    ("complex-cost", w.wasserstein, {"source": RHO, "target": RHO_E, "cost": D + 0j},
     ValueError, r"^cost: complex values are not allowed"),
    ("string-array-reward", w.value_iteration, {"mdp": MDP, "reward": [["1", "2"]] * 3},
     ValueError, r"^reward: expected numbers, got an array of strings"),
    ("lib-gamma-string", w.FiniteMDP, {"P": MDP.P, "mu0": MDP.mu0, "gamma": "0.9"},
     ValueError, r"^gamma: expected a number in \(0, 1\), got '0\.9' of type str"),
    ("gamma-bool", w.FiniteMDP, {"P": MDP.P, "mu0": MDP.mu0, "gamma": True},
     ValueError, r"^gamma: expected a number in \(0, 1\), got True of type bool"),
    ("gridworld-slip-string", w.gridworld, {"height": 2, "width": 2, "slip": "0.1"},
     ValueError, r"^slip: expected a real number, got '0\.1' of type str"),
    ("chain-start-float", w.chain, {"n_states": 4, "start": 1.5},
     ValueError, r"^start: expected an integer, got 1\.5"),
    # --- memory guards (limit MEMORY_LIMIT; each states what it would need)
    ("lib-memory-garnet", w.garnet, {"n_states": 10**6, "n_actions": 1000, "branching": 10},
     ValueError, r"^n_states, n_actions, branching: garnet\(1000000, 1000, 10\) draws "
     r"10000000000 transitions, which would need about 596 GiB of memory, more than the limit "
     r"of 1 GiB"),
    ("memory-garnet-dense", w.garnet, {"n_states": 3000, "n_actions": 100, "branching": 10},
     ValueError, r"^n_states, n_actions, branching: .* dense P of 900000000 entries "
     r"\(sparse=True avoids it\), which would need about 13\.\d GiB"),
    ("lib-memory-chain", w.chain, {"n_states": 10**6},
     ValueError, r"^n_states: chain\(1000000\) stores a dense \(S, 2, S\) P of 2000000000000 "
     r"entries, which would need about 29\.1 TiB"),
    ("lib-memory-euclidean-cost", w.euclidean_cost, {"features": np.zeros((10**6, 2))},
     ValueError, r"^features: the cost between its 1000000 rows is an \(n, n\) matrix, which "
     r"would need about 7\.28 TiB"),
    ("lib-memory-gridworld", w.gridworld, {"height": 3000, "width": 3000},
     ValueError, r"^height, width: gridworld\(3000, 3000\) has 9000000 states and 144000000 "
     r"stored transitions, which would need about 7\.59 GiB"),
    # refused before the (H, W) cell arrays exist (they alone are 9.3 GiB here)
    ("memory-gridworld-cells", w.gridworld, {"height": 100_000, "width": 100_000},
     ValueError, r"^height, width: gridworld\(100000, 100000\) has 10000000000 states .*, which "
     r"would need about 8\.23 TiB of memory, more than the limit of 1 GiB"),
    ("lib-memory-wasserstein", w.wasserstein,
     {"source": P_BIG, "target": P_BIG, "cost": np.broadcast_to(0.0, (N_BIG, N_BIG))},
     ValueError, r"^source, target: wasserstein\(method='emd'\) transports between supports of "
     r"15000 and 15000 points \(n = 15000\), which would need about 6\.71 GiB"),
    ("memory-wasserstein-lp", w.wasserstein,
     {"source": P_BIG, "target": P_BIG, "cost": np.broadcast_to(0.0, (N_BIG, N_BIG)),
      "method": "highs_primal"},
     ValueError, r"^source, target: wasserstein\(method='highs_primal'\) .* about 231 GiB"),
    ("memory-dense-P", _dense_P, {"P": SPARSE_MDP.transition_matrix},
     ValueError, r"^P: a dense \(S, A, S\) copy of this sparse P \(S=12000, A=4\) has "
     r"576000000 entries .*, which would need about 4\.29 GiB"),
    ("memory-sample-trajectories", w.sample_trajectories,
     {"mdp": MDP, "policy": UNIFORM, "n_trajectories": 10**9, "horizon": 3},
     ValueError, r"^n_trajectories, horizon: sample_trajectories stores 1000000000 trajectories "
     r"of 3 steps \(7000000000 int64 states and actions\), which would need about 159 GiB"),
    ("memory-restart-chain", w.sample_restart_chain,
     {"mdp": MDP, "policy": UNIFORM, "n_steps": 10**9, "n_chains": 100},
     ValueError, r"^n_steps, n_chains: sample_restart_chain stores 100 chains of 1000000000 steps "
     r".*, which would need about 1\.46 TiB"),
    ("memory-wail-rollouts", _wail_fit, {"n_rollouts": 10**9},
     ValueError, r"^n_rollouts, horizon: WAIL samples 1000000000 rollouts of 50 steps per "
     r"iteration, which would need about [\d.]+ TiB of memory, more than the limit of 1 GiB"),
    ("memory-gail-rollouts", _gail_fit, {"n_rollouts": 10**6, "horizon": 10**4},
     ValueError, r"^n_rollouts, horizon: GAIL samples 1000000 rollouts of 10000 steps"),
    ("memory-kl-schedule", w.kl_schedule,
     {"kind": "harmonic", "n_iterations": 10**12, "delta0": 0.1},
     ValueError, r"^n_iterations: kl_schedule returns 1000000000000 float64 step bounds, which "
     r"would need about 21\.8 TiB"),
    # an empty sparse P: the row sums are checked in chunks (no (S * A,) array of 3 GB)
    ("sparse-P-empty-rows", w.FiniteMDP,
     {"P": sp.csr_array((4 * 10**8, 1)), "mu0": [1.0], "gamma": 0.9},
     ValueError, r"^P: each row p\(\.\|s, a\) must sum to 1 \(tolerance 1e-08\); \(s, a\) = "
     r"\(0, 0\) sums to 0"),
    ("memory-sparse-P-conversion", w.FiniteMDP,
     {"P": sp.coo_array((4 * 10**8, 1)), "mu0": [1.0], "gamma": 0.9},
     ValueError, r"^P: converting this sparse P \(coo, float64, shape \(400000000, 1\), 0 stored "
     r"entries\) to float64 CSR, which would need about 2\.98 GiB"),
    ("memory-shortest-path-cost", w.graph_shortest_path_cost,
     {"graph": w.grid_state_graph(300, 300)},
     ValueError, r"^graph: the all-pairs distances of its 90000 nodes .* about 181 GiB"),
]


@pytest.fixture(autouse=True)
def _memory_limit(monkeypatch):
    monkeypatch.setenv(_validation.MEMORY_LIMIT_ENV, MEMORY_LIMIT)


@pytest.mark.parametrize(("func", "kwargs", "exc", "pattern"),
                         [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input(func, kwargs, exc, pattern):
    with pytest.raises(exc) as info:
        func(**kwargs)
    assert re.search(pattern, str(info.value)), str(info.value)
    # a clear error: raised by wail_ref itself, not a numpy/scipy/cvxpy exception passed through
    assert type(info.value) is exc


@pytest.mark.parametrize(("func", "pattern"), [(c[1], c[4]) for c in CASES],
                         ids=[c[0] for c in CASES])
def test_regex_names_an_argument(func, pattern):
    """The message starts with the names of arguments of the callable ("^a, b: ...")."""
    m = re.match(r"\^([A-Za-z_][\w/, ]*):", pattern)
    assert m, f"pattern does not start with '^argument:': {pattern!r}"
    params = set(inspect.signature(func).parameters)
    names = re.split(r", |/", m.group(1))
    assert set(names) <= params, f"{names} not all parameters of {func}: {sorted(params)}"


def test_table_covers_the_library_cases():
    """Every case of the list "Library: silent garbage and obscure errors" has a row (ids
    ``lib-...``)."""
    needed = {
        "zero_tol-negative", "zero_tol-string", "visit-action-out-of-range",
        "visit-state-out-of-range", "visit-negative",
        "visit-float", "visit-n_states-string", "lipschitz-nan-cost",
        "lipschitz-negative-cost", "temperature-gamma-2", "temperature-gamma-1",
        "temperature-gamma-string", "value-iteration-overflow", "ot-dual-epsilon-underflow",
        "garnet-seed-string", "garnet-seed-negative", "sample-trajectories-seed-string",
        "apprenticeship-unknown-solver", "apprenticeship-huge-entropy-weight", "complex-P",
        "gamma-string", "memory-garnet", "memory-chain", "memory-euclidean-cost",
        "memory-gridworld", "memory-wasserstein",
    }
    have = {c[0].removeprefix("lib-") for c in CASES if c[0].startswith("lib-")}
    assert have == needed
    assert len({c[0] for c in CASES}) == len(CASES)


# ------------------------------------------------------------------ what keeps working


def test_good_inputs_still_accepted():
    """The checks refuse only what they must: numpy scalars, generators, None, 0-d arrays."""
    assert w.temperature_for(np.float32(0.5), np.float64(0.5)) == pytest.approx(1.0)
    assert w.temperature_for(1, np.array(0.5)) == 2.0
    g1 = w.garnet(3, 2, 2, seed=np.random.default_rng(5))
    g2 = w.garnet(3, 2, 2, seed=np.random.default_rng(5))
    np.testing.assert_array_equal(g1.P, g2.P)
    assert w.garnet(3, 2, 2, seed=None).n_states == 3
    assert w.garnet(3, 2, 2, seed=np.int64(2**40)).n_states == 3
    t = w.sample_trajectories(MDP, UNIFORM, 2, 3, seed=np.random.SeedSequence(1))
    assert t.states.shape == (2, 4)
    freq = w.visit_frequencies(np.array([0, 2], np.int32), np.array([1, 1], np.uint8), 3, 2)
    np.testing.assert_array_equal(freq, [[0, 0.5], [0, 0], [0, 0.5]])
    assert w.policy_from_occupancy(RHO, zero_tol=np.float64(0.0)).shape == (3, 2)
    # largest reward whose values fit in float64 (|V| <= 1e307 / (1 - 0.9) = 1e308)
    v = w.value_iteration(MDP, reward=np.full((3, 2), 1e307)).v
    np.testing.assert_allclose(v, 1e308, rtol=1e-9)


def test_large_sparse_builds_pass_the_guard(monkeypatch):
    """5 x 10^4-state sparse gridworld and Garnet (estimates 45 MB and 64 MB) pass 1 GiB."""
    assert w.gridworld(224, 224, sparse=True).n_states == 224 * 224
    assert w.garnet(50_000, 4, 5, sparse=True).transition_matrix.shape == (200_000, 50_000)


def test_memory_limit_default_and_override(monkeypatch):
    monkeypatch.delenv(_validation.MEMORY_LIMIT_ENV)
    limit, source = _validation.memory_limit()
    assert limit == int(_validation.MEMORY_LIMIT_FRACTION * _validation.physical_memory())
    assert "50% of this machine's" in source
    for raw, want in [("2e9", 2 * 10**9), ("16GiB", 16 * 2**30), ("512M", 512 * 2**20)]:
        monkeypatch.setenv(_validation.MEMORY_LIMIT_ENV, raw)
        assert _validation.memory_limit()[0] == want
    for raw in ["abc", "-1", "0", "1 XB"]:
        monkeypatch.setenv(_validation.MEMORY_LIMIT_ENV, raw)
        with pytest.raises(ValueError, match=r"^WAIL_REF_MEMORY_LIMIT: expected a positive"):
            w.chain(3)


def _traced_peak(func) -> int:
    tracemalloc.start()
    try:
        func()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize(
    ("module", "build"),
    [
        (wail_ref.mdp, lambda: w.garnet(10_000, 4, 5, sparse=True)),
        (wail_ref.mdp, lambda: w.garnet(400, 4, 5, sparse=False)),
        (wail_ref.mdp, lambda: w.gridworld(100, 100, sparse=True)),
        (wail_ref.mdp, lambda: w.gridworld(20, 20, sparse=False)),
        (wail_ref.mdp, lambda: w.chain(500)),
        (wail_ref.costs, lambda: w.euclidean_cost(np.zeros((1500, 3)))),
        (wail_ref.costs, lambda: w.graph_shortest_path_cost(w.grid_state_graph(20, 20))),
        (wail_ref.occupancy, lambda: w.sample_trajectories(GARNET_50, UNIFORM_50, 20_000, 5)),
        (wail_ref.occupancy, lambda: w.sample_trajectories(GARNET_50, UNIFORM_50, 2_000, 200)),
        (wail_ref.occupancy,
         lambda: w.sample_restart_chain(GARNET_50, UNIFORM_50, 20, n_chains=5_000)),
        (wail_ref.convergence, lambda: w.kl_schedule("constant", 10**6, 0.1)),
        (wail_ref.convergence, lambda: w.kl_schedule("harmonic", 10**6, 0.1)),
    ],
    ids=["garnet-sparse", "garnet-dense", "grid-sparse", "grid-dense", "chain", "euclidean",
         "shortest-path", "trajectories-short", "trajectories-long", "restart-chain",
         "kl-constant", "kl-harmonic"],
)
def test_memory_estimates_bound_the_peak(monkeypatch, module, build):
    """Each estimate is within [0.9, 1.6] x the peak numpy allocation (tracemalloc), an
    independent measurement; measured 0.99-1.5 (the dense cases are within 1 %)."""
    seen = []
    real = _validation.check_memory

    def record(nbytes, *args, **kwargs):
        seen.append(nbytes)
        return real(nbytes, *args, **kwargs)

    monkeypatch.setattr(module, "check_memory", record)
    peak = _traced_peak(build)
    assert len(seen) == 1
    assert 0.9 * peak <= seen[0] <= 1.6 * peak, (seen[0], peak)
