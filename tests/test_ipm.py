"""IPMs (TV, MMD, W1): closed form == supremum over the reward class, and the reward attains it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wail_ref.costs import euclidean_cost
from wail_ref.ipm import IPMResult, gaussian_kernel, ipm
from wail_ref.ot import lipschitz_violation

SETTINGS = settings(max_examples=8, deadline=None)


@st.composite
def problems(draw, max_n: int = 8):
    n = draw(st.integers(2, max_n))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    x = rng.normal(size=(n, 2))

    def measure():
        w = rng.exponential(size=n) * (rng.random(n) > 0.3)
        w[rng.integers(n)] += 1.0
        return w / w.sum()

    return measure(), measure(), x


@SETTINGS
@given(problems())
def test_tv_closed_form_equals_sup(problem):
    p, q, _ = problem
    closed = ipm(p, q, "tv")
    sup = ipm(p, q, "tv", method="sup")
    assert closed.value == pytest.approx(np.abs(q - p).sum(), abs=1e-12)
    assert sup.value == pytest.approx(closed.value, abs=1e-7)
    for res in (closed, sup):
        assert np.abs(res.reward).max() <= 1 + 1e-7
        assert res.reward @ (q - p) == pytest.approx(res.value, abs=1e-7)


@SETTINGS
@given(problems(), st.sampled_from([0.3, 1.0, 3.0]))
def test_mmd_closed_form_equals_sup_and_witness_has_unit_norm(problem, bandwidth):
    p, q, x = problem
    k = gaussian_kernel(x, bandwidth)
    closed = ipm(p, q, "mmd", kernel=k)
    sup = ipm(p, q, "mmd", kernel=k, method="sup")
    assert sup.value == pytest.approx(closed.value, abs=1e-6)
    for res in (closed, sup):
        assert res.reward @ (q - p) == pytest.approx(res.value, abs=1e-6)
    # closed-form witness r = K alpha with alpha = (q - p) / value: ||r||_H^2 = alpha' K alpha
    alpha = (q - p) / closed.value
    assert alpha @ k @ alpha == pytest.approx(1.0, rel=1e-9)
    np.testing.assert_allclose(closed.reward, k @ alpha, atol=1e-12)


def test_mmd_linear_kernel_is_distance_of_mean_embeddings():
    # K = X X^T: the RKHS is linear functions, MMD = || E_q[x] - E_p[x] ||_2
    rng = np.random.default_rng(0)
    x = rng.normal(size=(6, 3))
    p, q = rng.dirichlet(np.ones(6)), rng.dirichlet(np.ones(6))
    want = np.linalg.norm(x.T @ q - x.T @ p)
    for method in ("closed_form", "sup"):
        assert ipm(p, q, "mmd", kernel=x @ x.T, method=method).value == pytest.approx(
            want, abs=1e-6
        )


@SETTINGS
@given(problems())
def test_w1_closed_form_equals_lipschitz_sup(problem):
    p, q, x = problem
    c = euclidean_cost(x)
    closed = ipm(p, q, "w1", cost=c)
    sup = ipm(p, q, "w1", cost=c, method="sup")
    assert sup.value == pytest.approx(closed.value, abs=1e-6)
    for res, tol in ((closed, 1e-10), (sup, 1e-6)):
        assert lipschitz_violation(res.reward, c) <= tol
        assert res.reward @ (q - p) == pytest.approx(res.value, abs=tol)
    # W1 is sandwiched by TV: min_{i!=j} d * ||q-p||_1 / 2 <= W1 <= diam * ||q-p||_1 / 2
    tv = ipm(p, q, "tv").value
    off = c[~np.eye(len(c), dtype=bool)]
    assert off.min() * tv / 2 - 1e-9 <= closed.value <= off.max() * tv / 2 + 1e-9


def test_shapes_and_golden_values():
    p = np.array([[0.5, 0.0], [0.0, 0.5]])
    q = np.array([[0.0, 0.5], [0.5, 0.0]])
    res = ipm(p, q, "tv")
    assert isinstance(res, IPMResult) and res.reward.shape == (2, 2)
    assert res.value == pytest.approx(2.0)  # disjoint supports: ||q - p||_1 = 2
    np.testing.assert_array_equal(res.reward, [[-1, 1], [1, -1]])
    assert ipm(p, p, "mmd", kernel=np.eye(4)).value == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "kl"}, "kind: expected one of"),
        ({"method": "dual"}, "method: expected one of"),
        ({"kind": "mmd"}, "kernel: required"),
        ({"kind": "mmd", "kernel": -np.eye(3)}, "kernel: must be positive semi-definite"),
        ({"kind": "mmd", "kernel": np.eye(2)}, r"kernel: expected shape \(3, 3\)"),
        ({"kind": "w1"}, "cost: required"),
        ({"kind": "w1", "cost": np.ones((3, 3))}, "cost: diagonal must be zero"),
        ({"kind": "w1", "cost": np.ones((3, 3)), "method": "sup"}, "cost: diagonal must be zero"),
        ({"kind": "tv", "cost": np.zeros((3, 3))}, "cost: only used"),
        ({"target": np.array([0.5, 0.5])}, "target: expected the shape"),
        ({"source": np.array([0.5, 0.6, -0.1])}, "source: entries must be non-negative"),
    ],
)
def test_bad_input(kwargs, match):
    args = {"source": np.array([0.2, 0.3, 0.5]), "target": np.array([0.5, 0.5, 0.0])}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ipm(**args)
