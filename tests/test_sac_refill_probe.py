"""``studies.sac_refill_probe`` on a tiny InvertedPendulum-v5 SAC run: each variant fills the
buffer as stated (sizes, sources), its update schedule moves only the networks it says (a frozen
critic stays bit-equal; a critic warm-up leaves the actor, hence its evaluation, unchanged), the
first evaluation equals the checkpoint's actor evaluated on its own, results merge by variant, and
bad arguments are one ``error:`` line."""

import json
import shutil

import pytest
import torch

pytest.importorskip("stable_baselines3")

from continuous.envs import env_spec
from continuous.experts.sac import build_config, train_sac_expert
from continuous.networks import SquashedGaussianPolicy
from continuous.rl.rollout import evaluate
from studies import sac_refill_probe

torch.set_num_threads(1)
ENV = "InvertedPendulum-v5"


def _args(run_dir, steps):
    return ["--env", ENV, "--learning-starts", "100", "--batch-size", "32", "--net-arch", "32,32",
            "--buffer-size", "2000", "--eval-every", "100", "--eval-episodes", "2",
            "--checkpoint-every", "100", "--final-episodes", "3", "--run-dir", str(run_dir),
            "--steps", str(steps)]


@pytest.fixture(scope="module")
def probed(tmp_path_factory):
    base = tmp_path_factory.mktemp("probe")
    run = base / "run"
    train_sac_expert(build_config(_args(run, 200))[0], log=lambda *_: None)
    shutil.copy(run / "checkpoint.pt", base / "older.pt")
    shutil.copy(run / "replay_buffer.pkl", base / "older_buffer.pkl")
    train_sac_expert(build_config(_args(run, 300))[0], log=lambda *_: None)
    out = base / "probe.json"
    # the default: every variant that --older and --saved-buffer allow
    sac_refill_probe.main([str(run), "--older", str(base / "older.pt"), "--saved-buffer",
                           str(run / "replay_buffer.pkl"), "--refill", "100", "--eval-at", "5,10",
                           "--episodes", "2", "--out", str(out)])
    recs = {r["variant"]: r for r in json.loads(out.read_text())["records"]}
    return base, run, out, recs


def test_fills_have_the_stated_size_and_sources(probed):
    _, _, _, recs = probed
    assert recs["policy"]["fill"]["transitions"] == 100
    assert recs["policy_large"]["fill"]["transitions"] == 800
    assert recs["older_actors"]["fill"]["transitions"] == 100
    assert recs["older_actors"]["older_steps"] == [200] and recs["policy"]["older_steps"] == []
    assert all(r["checkpoint_step"] == 300 and r["env_id"] == ENV for r in recs.values())
    assert set(recs) == set(sac_refill_probe.VARIANTS)
    assert recs["restored"]["fill"]["transitions"] == 300  # the saved buffer: every step so far
    assert recs["saved_sample"]["fill"]["transitions"] == 20 + 100


def test_saved_sample_is_drawn_from_the_saved_buffer(probed):
    """The first R / 5 transitions of the saved_sample fill are rows of replay_buffer.pkl."""
    from stable_baselines3.common.save_util import load_from_pkl

    _, run, _, _ = probed
    probe = sac_refill_probe.Probe(run, [], run / "replay_buffer.pkl")
    try:
        probe.fill(sac_refill_probe.VARIANTS["saved_sample"][0], 100)
        saved = load_from_pkl(run / "replay_buffer.pkl")
        rows = {tuple(o) for o in saved.observations[:300, 0]}
        got = probe.model.replay_buffer.observations[:20, 0]
        assert len({tuple(o) for o in got}) == 20 and all(tuple(o) in rows for o in got)
    finally:
        probe.close()


def test_schedules_move_only_the_networks_they_name(probed):
    _, _, _, recs = probed
    fc = recs["frozen_critic"]["rows"]
    assert [r["updates"] for r in fc] == [0, 5, 10]
    assert all(r["critic_moved"] == 0.0 for r in fc) and fc[-1]["actor_moved"] > 0
    cw = recs["critic_warmup"]["rows"]
    assert [r["updates"] for r in cw] == [0, 5, 10, 15, 20]
    # warm-up: critic moves, actor bit-equal, so the deterministic evaluation is the same
    assert all(r["actor_moved"] == 0.0 and r["return"] == cw[0]["return"] for r in cw[:3])
    assert cw[2]["critic_moved"] > 0 and cw[-1]["actor_moved"] > 0
    st = recs["policy"]["rows"]
    assert st[0]["actor_moved"] == st[0]["critic_moved"] == 0.0
    assert st[-1]["actor_moved"] > 0 and st[-1]["critic_moved"] > 0
    assert st[-1]["critic_loss"] is not None and st[0]["critic_loss"] is None


def test_first_evaluation_is_the_checkpoints_actor(probed):
    """Route 2: the actor saved in checkpoint.pt, as a SquashedGaussianPolicy, evaluated here."""
    _, run, _, recs = probed
    ck = torch.load(run / "checkpoint.pt", weights_only=False)
    spec = env_spec(ENV)
    pol = SquashedGaussianPolicy(spec.obs_dim, spec.act_dim, spec.action_low, spec.action_high,
                                 tuple(ck["hidden"]))
    pol.load_state_dict(ck["policy"])
    ev = evaluate(pol, spec, 2, seed=sac_refill_probe.EVAL_SEED)
    for r in recs.values():
        assert r["rows"][0]["return"] == pytest.approx(ev.mean, rel=1e-9)


def test_rerun_replaces_only_its_variant(probed, tmp_path):
    _, run, out, recs = probed
    out2 = tmp_path / "p.json"
    shutil.copy(out, out2)
    sac_refill_probe.main([str(run), "--refill", "50", "--eval-at", "5", "--episodes", "2",
                           "--out", str(out2), "--variants", "policy"])
    got = json.loads(out2.read_text())["records"]
    assert sorted(r["variant"] for r in got) == sorted(recs)
    assert next(r for r in got if r["variant"] == "policy")["refill"] == 50


@pytest.mark.parametrize("argv, msg", [(["--variants", "nope"], "unknown ['nope']"),
                                       (["--eval-at", "0"], "must be >= 1"),
                                       (["--variants", "restored"], "need --older / --saved-buffer"),
                                       (["--saved-buffer", "OLDBUF"], "was not written with the "
                                                                      "checkpoint of step 300")])
def test_errors(probed, tmp_path, capsys, argv, msg):
    base, run, _, _ = probed
    argv = [str(base / "older_buffer.pkl") if x == "OLDBUF" else x for x in argv]
    with pytest.raises(SystemExit) as e:
        sac_refill_probe.main([str(run), "--out", str(tmp_path / "o.json"), *argv])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and msg in err


def test_section_quotes_the_records(probed):
    from report._format import f, todo
    from report.results_experts import refill_probe_section

    _, _, out, recs = probed
    text = "\n".join(refill_probe_section(json.loads(out.read_text()), f, todo))
    fc = recs["frozen_critic"]
    row = next(ln for ln in text.splitlines() if ln.startswith("| `frozen_critic` |"))
    assert f"| {f(fc['fill']['transitions'])} |" in row
    assert ", ".join(f"{f(x['return'], 0)} ({f(x['length'], 0)})" for x in fc["rows"]) in row
    start = recs["policy"]["rows"][0]["return"]
    fresh = [next(x["return"] for x in recs[v]["rows"] if x["updates"] == 5)
             for v in ("policy", "older_actors", "policy_large")]
    assert f"take the evaluation from {f(start, 0)} to {f(min(fresh), 0)}–{f(max(fresh), 0)} after 5 " \
           "updates" in text
    assert "TODO" in "\n".join(refill_probe_section(None, f, todo))
