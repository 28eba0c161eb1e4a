"""Reward surfaces (``python -m continuous.plot reward-surface``): the PCA board, the segment
Lipschitz estimate against closed forms, and the CLI on tiny CartPole runs."""

import json

import numpy as np
import pytest
import torch

from continuous import plot
from continuous.demos.dataset import Demonstrations, save_demos
from continuous.envs import env_spec
from continuous.networks import make_policy
from continuous.plot import pca_board, segment_lipschitz
from continuous.train import TrainConfig, train

torch.set_num_threads(1)


def _affine(mu, sd):
    return lambda x: (np.asarray(x) - mu) / sd


@pytest.mark.parametrize("seed", [0, 1])
def test_segment_lipschitz_of_a_linear_reward_is_its_slope_per_segment(seed):
    """r(x) = a z_0 + b with z = (x - mu) / sd is linear along each segment, with slope
    a |dz_0| / |dz| fixed by the endpoints: the estimate's max / median are those of the
    closed form over the same segments (same seed draws the same endpoints)."""
    rng = np.random.default_rng(seed)
    src, tgt = rng.normal(size=(40, 3)), rng.normal(2.0, 1.5, size=(30, 3))
    mu, sd, a = np.array([0.1, -1.0, 2.0]), np.array([0.5, 2.0, 1.0]), 3.0
    scale = _affine(mu, sd)
    got = segment_lipschitz(lambda x: a * scale(x)[:, 0] + 7.0, scale, src, tgt,
                            n_segments=64, n_points=9, seed=seed)
    g = np.random.default_rng(seed)
    x = src[g.integers(40, size=64)]
    y = tgt[g.integers(30, size=64)]
    dz = scale(y) - scale(x)
    slopes = a * np.abs(dz[:, 0]) / np.linalg.norm(dz, axis=1)
    assert got["max"] == pytest.approx(slopes.max(), rel=1e-9)
    assert got["median"] == pytest.approx(np.median(slopes), rel=1e-9)
    assert got["max"] <= a * (1 + 1e-12)  # |w| bounds the slope of w . z


def test_segment_lipschitz_of_a_distance_is_at_most_one():
    rng = np.random.default_rng(3)
    src, tgt = rng.normal(size=(20, 4)), rng.normal(size=(20, 4))
    c = rng.normal(size=4)
    ident = _affine(np.zeros(4), np.ones(4))
    got = segment_lipschitz(lambda x: np.linalg.norm(x - c, axis=1), ident, src, tgt,
                            n_segments=100, n_points=17)
    assert 0.0 < got["max"] <= 1.0 + 1e-9
    with pytest.raises(ValueError, match="n_points"):
        segment_lipschitz(lambda x: x[:, 0], ident, src, tgt, n_points=1)


def test_pca_board_spans_the_top_variance_plane_and_inverts():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 5)) @ rng.normal(size=(5, 5)) + 3.0
    b = pca_board(x, n=7)
    # the projected variance is the sum of the covariance's two largest eigenvalues
    ev = np.linalg.eigvalsh(np.cov(x.T, bias=True))
    assert b.projected.var(0).sum() == pytest.approx(ev[-2:].sum(), rel=1e-9)
    # the grid maps back by the inverse PCA and projects onto its own coordinates
    z = (b.features.double().numpy() - b.mean) @ b.components.T
    np.testing.assert_allclose(z, np.stack([b.g1.ravel(), b.g2.ravel()], 1), atol=1e-4)
    assert b.features.shape == (49, 5)


def test_pca_board_in_standardised_units():
    """With a scale (m, sigma) the PCA is of (x - m) / sigma: a coordinate with a huge raw
    variance no longer owns the plane, the grid still maps back exactly, and the explained
    shares are the standardised covariance's top two eigenvalues over its trace."""
    rng = np.random.default_rng(1)
    x = rng.normal(size=(300, 4)) * np.array([1000.0, 1.0, 1.0, 1.0])
    x[:, 1] += x[:, 2]  # the structure is in the small coordinates
    raw = pca_board(x, n=5)
    assert abs(raw.components[0, 0]) > 0.99 and not raw.standardised
    m, sd = x.mean(0), x.std(0)
    b = pca_board(x, n=5, scale=(m, sd))
    assert b.standardised and abs(b.components[0, 0]) < 0.9
    z = ((b.features.double().numpy() - m) / sd - b.mean) @ b.components.T
    np.testing.assert_allclose(z, np.stack([b.g1.ravel(), b.g2.ravel()], 1), atol=1e-3)
    ev = np.linalg.eigvalsh(np.cov(((x - m) / sd).T, bias=True))
    np.testing.assert_allclose(b.explained, ev[::-1][:2] / ev.sum(), rtol=1e-9)
    with pytest.raises(ValueError, match="std > 0"):
        pca_board(x, scale=(m, np.zeros(4)))
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        pca_board(x, scale=(m[:3], sd[:3]))


def test_pca_board_of_selected_columns_holds_the_others_at_the_expert_mean():
    """With columns C (a reward's feature selection) the plane is the top-variance plane of
    the coordinates C: the components are 0 elsewhere, the board holds the other coordinates
    at the expert mean, and the explained shares are over C's covariance."""
    rng = np.random.default_rng(2)
    x = rng.normal(size=(300, 5)) * np.array([100.0, 1.0, 2.0, 50.0, 1.0])
    cols = np.array([1, 2, 4])
    b = pca_board(x, n=5, columns=cols)
    assert np.all(b.components[:, [0, 3]] == 0)
    np.testing.assert_allclose(b.features.double().numpy()[:, [0, 3]],
                               np.broadcast_to(x.mean(0)[[0, 3]], (25, 2)), rtol=1e-6)
    ev = np.linalg.eigvalsh(np.cov(x[:, cols].T, bias=True))
    np.testing.assert_allclose(b.explained, ev[::-1][:2] / ev.sum(), rtol=1e-9)
    assert b.projected.var(0).sum() == pytest.approx(ev[-2:].sum(), rel=1e-9)


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    """Tiny WAIL, GAIL and BC CartPole runs from demos of an untrained policy."""
    d = tmp_path_factory.mktemp("rs")
    spec = env_spec("cartpole")
    torch.manual_seed(0)
    save_demos(Demonstrations.from_policy(make_policy(spec), spec, 2, seed=0), d / "demos.npz")
    runs = {}
    for algo in ("wail", "gail", "bc"):
        train(TrainConfig(env="cartpole", algo=algo, demos=1, steps=64, n_envs=2,
                          steps_per_env=16, vf_epochs=1, reward_minibatch=32, bc_epochs=2,
                          bc_init_epochs=0, eval_episodes=1, progress=False,
                          demo_file=str(d / "demos.npz"), out=str(d / algo)))
        (runs[algo],) = (d / algo).iterdir()
    return runs


def test_reward_surfaces_wrap_at_four_panels_a_row(tiny_runs, tmp_path):
    """Five panels are drawn as two rows of four (one hidden), not one strip of five: the
    figure's height over width is (2 x 4.3) / (4 x 5.5) = 0.39, against 4.3 / 27.5 = 0.16."""
    import matplotlib.image

    runs = [tiny_runs["wail"], tiny_runs["gail"]] * 2 + [tiny_runs["wail"]]
    png, js = plot.plot_reward_surfaces(runs, tmp_path / "five.png", n=6, n_segments=4,
                                        policy_episodes=1)
    h, w = matplotlib.image.imread(png).shape[:2]
    assert 0.3 < h / w < 0.5
    assert len(json.loads(js.read_text())["runs"]) == 5


def test_reward_surface_cli(tiny_runs, tmp_path, capsys):
    out = tmp_path / "rs.png"
    plot.main(["reward-surface", str(tiny_runs["wail"]), str(tiny_runs["gail"]), "--out",
               str(out), "--grid", "12", "--segments", "16", "--policy-episodes", "1"])
    assert out.read_bytes()[:4] == b"\x89PNG"
    rep = json.loads(out.with_suffix(".json").read_text())["runs"]
    assert [r["algo"] for r in rep] == ["wail", "gail"]
    assert all(r["pca"] == "raw" and 0 < sum(r["pca_explained"]) <= 1 + 1e-9 for r in rep)
    for r in rep:
        lip, sc = r["lipschitz"], r["lipschitz_scaled"]
        assert np.isfinite(lip["max"]) and lip["max"] >= lip["p95"] >= lip["median"] >= 0
        span = r["board_reward_max"] - r["board_reward_min"]
        assert sc["max"] == pytest.approx(lip["max"] / span)
        assert r["expert_pairs"] > 0 and r["policy_pairs"] > 0
    # the surface is the reward on the board, rescaled to [0, 1]
    rew = plot.LearnedReward.from_run(tiny_runs["gail"])
    board = pca_board(np.zeros((3, 6)) + np.eye(3, 6), n=5)
    z, lo, hi = plot.reward_surface(rew, board)
    assert z.min() == 0.0 and z.max() == pytest.approx(1.0)
    np.testing.assert_allclose(z * (hi - lo) + lo, rew(board.features).reshape(5, 5),
                               rtol=1e-6, atol=1e-6)
    assert (rew(board.features) > 0).all()  # GAIL's -log D is positive
    # --json puts the same numbers elsewhere, with the command and settings that made them
    js = tmp_path / "numbers" / "rs.json"
    plot.main(["reward-surface", str(tiny_runs["wail"]), "--out", str(tmp_path / "w.png"),
               "--json", str(js), "--grid", "12", "--segments", "16", "--policy-episodes", "1"])
    doc = json.loads(js.read_text())
    assert not (tmp_path / "w.json").exists()
    assert doc["command"].startswith("python -m continuous.plot reward-surface ")
    assert doc["settings"] == {"grid": 12, "segments": 16, "policy_episodes": 1, "seed": 0,
                               "pca": "raw"}
    assert doc["runs"] == rep[:1]  # seeded rollouts and segments: the same numbers
    # --pca standardised: another plane, the same segments (the Lipschitz numbers do not
    # depend on the board; their [0, 1]-scaled values do, through the board's reward range)
    js2 = tmp_path / "std.json"
    plot.main(["reward-surface", str(tiny_runs["wail"]), "--out", str(tmp_path / "s.png"),
               "--json", str(js2), "--grid", "12", "--segments", "16", "--policy-episodes", "1",
               "--pca", "standardised"])
    std = json.loads(js2.read_text())["runs"][0]
    assert std["pca"] == "standardised" and std["lipschitz"] == rep[0]["lipschitz"]
    with pytest.raises(SystemExit) as e:
        plot.main(["reward-surface", str(tiny_runs["bc"]), "--out", str(tmp_path / "b.png")])
    assert e.value.code == 2 and "only WAIL and GAIL" in capsys.readouterr().err


@pytest.mark.parametrize("name,corrupt,msg", [
    ("final_model.pt", lambda b: b[: len(b) // 2],
     r"^error: RUN_DIR: .*final_model\.pt is not a readable checkpoint \(truncated, or not "
     r"written by torch\.save"),
    ("final_model.pt", lambda b: b"", r"^error: RUN_DIR: .*final_model\.pt is empty \(0 bytes\)"),
    ("config.json", lambda b: b[: len(b) // 2],
     r"^error: RUN_DIR: .*config\.json is not valid JSON: truncated"),
], ids=["model-truncated", "model-empty", "config-torn"])
def test_reward_surface_of_a_torn_run_file_is_one_error_line(tiny_runs, tmp_path, capsys, name,
                                                             corrupt, msg):
    import re
    import shutil

    d = tmp_path / "run"
    shutil.copytree(tiny_runs["wail"], d)
    (d / name).write_bytes(corrupt((d / name).read_bytes()))
    with pytest.raises(SystemExit) as e:
        plot.main(["reward-surface", str(d), "--out", str(tmp_path / "rs.png"), "--grid", "4",
                   "--segments", "4", "--policy-episodes", "1"])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert e.value.code == 2 and "Traceback" not in err and len(lines) == 1, err
    assert re.search(msg, lines[0]), lines[0]


def test_curves_of_a_torn_metrics_file(tiny_runs, tmp_path, capsys):
    """A torn last line of metrics.jsonl (a kill) is skipped with a note; a malformed line
    elsewhere is one error line naming the file and the line; a torn results.json is named."""
    import shutil

    d = tmp_path / "run"
    shutil.copytree(tiny_runs["wail"], d)
    m = d / "metrics.jsonl"
    good = m.read_text()
    m.write_text(good + '{"iteration": 9, "ste')
    assert plot.read_metrics(d) == plot.read_metrics(tiny_runs["wail"])
    assert "skipped a torn last line" in capsys.readouterr().err
    m.write_text("not json\n" + good)
    with pytest.raises(SystemExit) as e:
        plot.main([str(d), "--out", str(tmp_path / "c.png")])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and "\n" not in err
    assert err.startswith("error: RUN_DIR: ") and "metrics.jsonl, line 1: not a JSON record" in err
    m.write_text(good)
    (d / "results.json").write_text('{"eval_return_mean": 1')
    with pytest.raises(SystemExit) as e:
        plot.main([str(d), "--group", "--out", str(tmp_path / "g.png")])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and "results.json is not valid JSON: truncated" in err


def test_usage_errors_are_one_line_and_a_pointer_to_help(capsys):
    for argv, prog in ((["--grid", "x"], "python -m continuous.plot"),
                       (["reward-surface", "r", "--grid", "x"],
                        "python -m continuous.plot reward-surface")):
        with pytest.raises(SystemExit) as e:
            plot.main(argv)
        lines = capsys.readouterr().err.splitlines()
        assert e.value.code == 2 and len(lines) == 2, lines
        assert lines[0].startswith(f"{prog}: error: ") and lines[1] == f"see '{prog} --help'"
