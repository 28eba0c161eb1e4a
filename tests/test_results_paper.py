"""``report.results_paper``: the generic reader of our committed results and the
"Ours beside the paper" section built from it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import report.paper_values as pv
import report.results_paper as rp
from report._format import f

ROOT = Path(__file__).resolve().parents[1]
RES = ROOT / "benchmarks" / "results"


def _bench(env="hopper", overrides=None, scores=(0.5, 0.7)):
    return {"benchmark": "b", "env": env, "demos": 1, "overrides": overrides or {},
            "per_algo": {}, "runs": [
                {"algo": "wail", "seed": s, "steps": 1000, "normalized_score": x}
                for s, x in enumerate(scores)]}


def _sweep(rows, axes=()):
    cols = [*rp.SWEEP_COLUMNS[:6], *axes, *rp.SWEEP_COLUMNS[6:]]
    base = dict.fromkeys(cols)
    return {"sweep": "s.toml", "columns": cols, "rows": [{**base, **r} for r in rows]}


def test_sweep_columns_are_the_sweeps():
    sweep = pytest.importorskip("continuous.sweep")
    assert tuple(sweep.COLUMNS) == rp.SWEEP_COLUMNS


def test_read_runs_of_a_benchmark_summary():
    rows = rp.read_runs(_bench(overrides={"bc_init_epochs": 0, "demo_subsample": 20}))
    assert [r["seed"] for r in rows] == [0, 1]
    assert rows[0] == {"task": "hopper", "method": "wail", "demos": 1, "seed": 0,
                       "demo_subsample": 20, "steps": 1000, "score": 0.5,
                       "settings": "bc_init_epochs=0",
                       "policy_step": rp.OLDER_FORMAT_POLICY_STEP}
    assert rp.read_runs(_bench())[0]["demo_subsample"] == 1  # before the option: all pairs


def test_sweep_row_settings_come_from_the_runs_config(tmp_path):
    """A scalar override of a grid (no column in the sweep table) is read off the run's
    config.json: it differs from TrainConfig's default for the task; fields at their default,
    the grid's own columns and fields that change nothing are not settings."""
    import dataclasses

    from continuous.train import TrainConfig

    cfg = dataclasses.asdict(TrainConfig(env="humanoid", algo="wail", seed=2, steps=7,
                                         epsilon=0.05, absorbing_input="cost",
                                         checkpoint_every=3))
    assert rp.config_settings(cfg) == {"absorbing_input": "cost", "epsilon": 0.05}
    assert rp.config_settings({"env": "nope", "algo": "wail"}) is None
    run = tmp_path / "humanoid__wail__d1__s2__ab"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"config": cfg}))
    doc = _sweep([{"task": "humanoid", "algo": "wail", "demos": 1, "seed": 2, "demo_subsample": 20,
                   "steps": 7, "normalized_score": 0.1, "status": "ok",
                   "run_dir": f"runs/{run.name}"}])
    (row,) = rp.read_runs(doc, tmp_path)
    assert row["settings"] == 'absorbing_input="cost", epsilon=0.05'
    (row,) = rp.read_runs(doc)  # no committed run directory: the table's columns only
    assert row["settings"] == ""


def test_read_runs_of_a_sweep_table_keeps_ok_rows_and_the_extra_axes():
    doc = _sweep([
        {"task": "reacher", "algo": "gail", "demos": 4, "seed": 0, "demo_subsample": 1,
         "steps": 10, "normalized_score": 0.2, "status": "ok", "entropy_weight": 0.001},
        {"task": "reacher", "algo": "gail", "demos": 4, "seed": 1, "demo_subsample": 1,
         "steps": 10, "normalized_score": 0.4, "status": "ok", "entropy_weight": 0.0},
        {"task": "reacher", "algo": "wail", "demos": 4, "seed": 0, "status": "failed",
         "error": "boom"},
    ], axes=("entropy_weight",))
    rows = rp.read_runs(doc)
    assert [(r["method"], r["settings"]) for r in rows] == [
        ("gail_entropy", "entropy_weight=0.001"), ("gail", "entropy_weight=0.0")]
    assert rp.read_runs({"rows": [], "columns": ["x"]}) is None
    assert rp.read_runs({"configs": {}}) is None and rp.read_runs([1, 2]) is None


def test_collect_groups_per_file_and_protocol(tmp_path):
    (tmp_path / "a.json").write_text(json.dumps(_bench(scores=(0.5, 0.7, 0.9))))
    (tmp_path / "b.json").write_text(json.dumps(_bench(overrides={"demo_subsample": 20},
                                                       scores=(0.1,))))
    (tmp_path / "garnet.json").write_text(json.dumps(_bench(env="finite-garnet")))
    (tmp_path / "other.json").write_text(json.dumps({"configs": {}}))
    (tmp_path / "broken.json").write_text("{")
    (tmp_path / "a_runs" / "r").mkdir(parents=True)  # a run's own files are not summaries
    (tmp_path / "a_runs" / "r" / "x.json").write_text(json.dumps(_bench()))
    (tmp_path / "sweep").mkdir()
    (tmp_path / "sweep" / "sweep_results.json").write_text(json.dumps(_sweep([
        {"task": "hopper", "algo": "wail", "demos": 1, "seed": 0, "demo_subsample": 20,
         "steps": 5, "normalized_score": 0.3, "status": "ok"}])))
    cells = rp.collect(tmp_path)
    assert [(c.source, c.demo_subsample, c.scores) for c in cells] == [
        ("a.json", 1, (0.5, 0.7, 0.9)), ("b.json", 20, (0.1,)),
        ("sweep/sweep_results.json", 20, (0.3,))]
    a = cells[0]
    assert a.mean == pytest.approx(0.7)
    assert a.std == pytest.approx((0.08 / 3) ** 0.5)  # ddof 0: sqrt((0.04 + 0 + 0.04) / 3)
    assert cells[1].std == 0.0 and a.steps == 1000


def test_a_grid_that_starts_from_another_grids_runs_shows_each_cell_once(tmp_path):
    # ten.json extends five.json's cell with more seeds: its first runs are copies (same run
    # names, same scores), so the cell is shown once, from ten.json; a cell whose runs differ
    # (other.json: same name, another score) is another cell
    def rows(seeds, score=lambda s: 0.1 * s):
        return [{"task": "reacher", "algo": "wail", "demos": 1, "seed": s, "demo_subsample": 1,
                 "steps": 5, "normalized_score": score(s), "status": "ok",
                 "run_dir": f"runs/reacher__wail__d1__s{s}__abc"} for s in seeds]
    (tmp_path / "five.json").write_text(json.dumps(_sweep(rows(range(5)))))
    (tmp_path / "ten.json").write_text(json.dumps(_sweep(rows(range(10)))))
    (tmp_path / "other.json").write_text(json.dumps(_sweep(rows([0], lambda s: 0.9))))
    (tmp_path / "same.json").write_text(json.dumps(_sweep(rows([7, 8]))))
    assert [(c.source, len(c.scores)) for c in rp.collect(tmp_path)] == [
        ("other.json", 1), ("ten.json", 10)]
    (tmp_path / "ten.json").unlink()  # equal sets: one of them, the first by name
    (tmp_path / "twin.json").write_text(json.dumps(_sweep(rows(range(5)))))
    assert [(c.source, len(c.scores)) for c in rp.collect(tmp_path)] == [
        ("five.json", 5), ("other.json", 1), ("same.json", 2)]


def test_section_puts_every_paper_cell_beside_ours_or_not_run(tmp_path):
    (tmp_path / "a.json").write_text(json.dumps(_bench(scores=(0.5, 0.7, 0.9))))
    text = "\n".join(rp.section(tmp_path, ROOT, f))
    lines = [ln for ln in text.splitlines() if ln.startswith("| ") and not ln.startswith("| N ")]
    n_cells = sum(len(pv.paper_demo_counts(t)) * len(pv.paper_methods(t)) for t in pv.TASKS)
    assert len(lines) == n_cells == 145
    assert sum("not run" in ln for ln in lines) == n_cells - 1
    (ours,) = [ln for ln in lines if "not run" not in ln]
    # the paper's Hopper WAIL, 1 demo, 7091.54 +- 4.43 on its own scale, then ours
    assert ours.startswith("| 1 | WAIL | 7091.54 ± 4.43 | 1.000 ± 6.26e-04 | 25M | 0.700 ± 0.163 "
                           f"| 3 | 1k | all pairs (k = 1) | defaults, policy step "
                           f"{rp.OLDER_FORMAT_POLICY_STEP}; `a.json` |")
    assert "1 of the paper's 145 cells" in text


def test_a_run_of_an_earlier_policy_step_is_read_against_it():
    """A config holding an earlier policy step's values is that step's run with default
    settings (not four overrides); one that also sets another field keeps that as a setting;
    the newest policy step of a cell wins where both were run."""
    import dataclasses

    from continuous.train import EARLIER_POLICY_STEPS, TrainConfig

    (name, step), *_ = EARLIER_POLICY_STEPS.items()  # the oldest step comes first
    assert rp.OLDER_FORMAT_POLICY_STEP == name  # the older files' configs hold that step
    cfg = dataclasses.asdict(TrainConfig(env="hopper", algo="wail")) | step
    assert rp.config_settings(cfg) == {"policy_step": name}
    assert rp.config_settings(cfg | {"epsilon": 0.5}) == {"epsilon": 0.5, "policy_step": name}
    now = dataclasses.asdict(TrainConfig(env="hopper", algo="wail"))
    assert rp.config_settings(now) == {}
    # classic control's defaults still hold lambda 0.97 / log-std -0.5: not an earlier step
    cart = dataclasses.asdict(TrainConfig(env="cartpole", algo="wail"))
    assert rp.config_settings(cart) == {}
    old = rp.OurCell("hopper", "wail", 1, 20, "", "a.json", (0.5,), 10, (), name)
    new = rp.OurCell("hopper", "wail", 1, 20, "", "b.json", (0.9,), 10)
    other = rp.OurCell("hopper", "gail", 1, 20, "", "a.json", (0.4,), 10, (), name)
    assert rp.newest_policy_step([old, new, other]) == [new, other]
    # of two earlier steps the later one (EARLIER_POLICY_STEPS lists them oldest first)
    later = list(EARLIER_POLICY_STEPS)[-1]
    assert later != name
    mid = rp.OurCell("hopper", "wail", 1, 20, "", "c.json", (0.7,), 10, (), later)
    assert rp.newest_policy_step([old, mid, other]) == [mid, other]
    assert rp.newest_policy_step([mid, old, new]) == [new]


def test_committed_summaries_agree_with_their_own_per_algo_statistics():
    cells = {(c.source, c.method): c for c in rp.collect(RES)}
    for name in ("bench_continuous_imitation.json", "bench_continuous_imitation_walker.json"):
        doc = json.loads((RES / name).read_text())
        for algo, s in doc["per_algo"].items():
            c = cells[(name, algo)]
            assert len(c.scores) == s["n_seeds"]
            assert c.mean == pytest.approx(s["normalized_mean"], rel=1e-12)
            assert c.std == pytest.approx(s["normalized_std"], rel=1e-9)


def test_reward_surface_section_quotes_the_committed_numbers_and_what_is_missing():
    docs = [(n, json.loads((RES / n).read_text())) for n in rp.SURFACE_FILES
            if (RES / n).exists()]
    assert docs, "no committed reward-surface file"
    text = "\n".join(rp.reward_surface_section(docs, ROOT, f, lambda what, cmd: "TODO"))
    runs = [r for _, d in docs for r in d["runs"]]
    for r in runs:
        lip, sc = r["lipschitz"], r["lipschitz_scaled"]
        assert f"{f(lip['max'])} / {f(lip['p95'])} / {f(lip['median'])}" in text
        assert f"{f(sc['max'])} / {f(sc['p95'])} / {f(sc['median'])}" in text
    assert {r["algo"] for r in runs} == {"wail", "gail"}
    for ln in (ln for ln in text.splitlines() if ln.startswith("![")):
        assert (ROOT / "docs" / ln[ln.index("(") + 1:-1]).exists()
    humanoid = any(r["env_id"].startswith("Humanoid") for r in runs)
    assert ("Humanoid — the task of the paper's Fig. 3 — is not drawn" in text) == (not humanoid)
    assert ("no N = 25 run is drawn" in text) == (25 not in {r["demos"] for r in runs})
    wail = {r["run_dir"]: r for r in runs if r["algo"] == "wail"}  # a run drawn on two planes
    over = sum(r["lipschitz"]["max"] > 1.0 for r in wail.values())
    assert f"above 1 on {over} of {len(wail)} WAIL runs drawn" in text
    # a missing file is a TODO, not an error
    missing = rp.reward_surface_section([("nothing.json", None)], ROOT, f,
                                        lambda what, cmd: "TODO")
    assert missing[-1] == "TODO"


def test_surface_comparison_names_the_smoother_reward_per_task_and_n():
    def run(algo, demos, p95, env="Hopper-v5", k=20):
        return {"algo": algo, "demos": demos, "env_id": env, "demo_subsample": k,
                "lipschitz_scaled": {"p95": p95}}
    lines = rp.surface_comparison([run("wail", 1, 0.1), run("gail", 1, 0.3),
                                   run("wail", 25, 0.4), run("gail", 25, 0.2),
                                   run("wail", 4, 0.1)], f)  # N = 4 has no GAIL: left out
    assert len(lines) == 2
    assert "N = 1," in lines[0] and "WAIL's surface is the smoother" in lines[0]
    assert f(3.0) in lines[0]
    assert "N = 25," in lines[1] and "GAIL's surface is the smoother" in lines[1]


def test_surface_comparison_pairs_the_methods_by_seed():
    def run(algo, seed, p95):
        return {"algo": algo, "demos": 1, "env_id": "Walker2d-v5", "demo_subsample": 20,
                "seed": seed, "lipschitz_scaled": {"p95": p95}}
    (line,) = rp.surface_comparison([run("wail", 0, 0.1), run("gail", 0, 0.3),
                                     run("wail", 1, 0.5), run("gail", 1, 0.2),
                                     run("wail", 2, 0.2), run("gail", 2, 0.4),
                                     run("wail", 3, 0.0)], f)  # seed 3 has no GAIL: left out
    assert "3 seeds" in line and "smoother in 2 of 3 seeds" in line
    assert f"WAIL {f((0.1 + 0.5 + 0.2) / 3)} ({f(0.1)}, {f(0.5)}, {f(0.2)})" in line
    assert f"GAIL {f(0.3)} ({f(0.3)}, {f(0.2)}, {f(0.4)})" in line


def test_figure_series_pools_default_cells_by_protocol_and_skips_ablations(tmp_path):
    cell = lambda demos, k, scores, settings="", src="a.json": rp.OurCell(  # noqa: E731
        "hopper", "wail", demos, k, settings, src, tuple(scores), 1000)
    cells = [cell(1, 20, [0.2, 0.4]), cell(1, 20, [0.9], src="b.json"), cell(4, 20, [0.5]),
             cell(1, 1, [1.0, 0.8]), cell(1, 20, [0.0], settings="bc_init_epochs=0")]
    series = rp.figure_series(cells)["hopper"]
    ours = {s["demo_subsample"]: s["points"] for s in series if s["side"] == "ours"}
    # k = 20 at N = 1 pools the seeds of both files: (0.2, 0.4, 0.9), computed by hand
    (d1, m1, s1, n1), (d4, m4, _, n4) = ours[20]
    assert (d1, n1, d4, n4) == (1, 3, 4, 1)
    assert m1 == pytest.approx(0.5) and s1 == pytest.approx(((0.09 + 0.01 + 0.16) / 3) ** 0.5)
    assert m4 == 0.5 and ours[1] == [(1, pytest.approx(0.9), pytest.approx(0.1), 2)]
    paper = next(s for s in series if s["side"] == "paper" and s["method"] == "gail")
    assert [p[0] for p in paper["points"]] == list(pv.paper_demo_counts("hopper"))
    assert paper["points"][0][1] == pytest.approx(pv.paper_normalized("hopper", "gail", 1).mean)
    out = rp.plot_figure(cells, tmp_path / "fig.png")
    assert out.stat().st_size > 10_000


def test_pairs_label_uses_english_ordinals():
    from report.results_paper import _pairs

    assert _pairs(1) == "all pairs (k = 1)"
    assert [_pairs(k).split()[1] for k in (2, 3, 10, 11, 12, 20, 21, 22)] == [
        "2nd", "3rd", "10th", "11th", "12th", "20th", "21st", "22nd"]


def test_sweep_progress_lists_only_tables_with_pending_rows(tmp_path):
    from report.results_paper import sweep_progress

    cols = ["task", "status"]
    (tmp_path / "half.json").write_text(json.dumps({"columns": cols, "rows": [
        {"task": "hopper", "status": "ok"}, {"task": "hopper", "status": "pending"},
        {"task": "walker", "status": "failed"}]}))
    (tmp_path / "done.json").write_text(json.dumps({"columns": cols, "rows": [
        {"task": "hopper", "status": "ok"}]}))
    (tmp_path / "other.json").write_text(json.dumps({"runs": []}))
    assert sweep_progress(tmp_path) == [("half.json", 1, 3)]


def test_agreement_compares_default_cells_with_the_paper_and_pairs_protocols():
    from report._format import f

    paper = pv.paper_normalized("hopper", "bc", 1).mean
    cells = [
        rp.OurCell("hopper", "bc", 1, 1, "", "a.json", (0.9, 0.95), 0),          # far from paper
        rp.OurCell("hopper", "bc", 1, 20, "", "b.json", (paper, paper + 0.05), 0),  # agrees
        rp.OurCell("hopper", "bc", 1, 1, "", "c.json", (0.0, 0.0), 0),           # repeat: dropped
        rp.OurCell("hopper", "gail", 1, 1, "bc_init_epochs=0", "d.json", (0.0, 0.1), 1),  # settings
        rp.OurCell("hopper", "wail", 1, 1, "", "e.json", (0.5,), 1),              # one seed
    ]
    a = rp.agreement(cells)
    assert [(r["method"], r["k"], r["agree"]) for r in a["rows"]] == [("bc", 1, False),
                                                                      ("bc", 20, True)]
    assert a["subsampling"] == [{"task": "hopper", "method": "bc", "demos": 1, "k": 20,
                                 "all_pairs": pytest.approx(0.925),
                                 "subsampled": pytest.approx(paper + 0.025), "paper": paper}]
    text = rp.agreement_paragraph(cells, f)[0]
    assert "(k = 1): 0 of 1 cells agree; not: hopper BC N = 1: ours 0.925" in text
    assert "(k > 1): 1 of 1 cells agree." in text and "every 20th pair" in text
    assert rp.agreement_paragraph(cells[3:], f) == []


def _bc_doc(scores: dict) -> dict:
    """A bc_protocol.json with the given {(protocol, actions, N): [scores...]} on Hopper."""
    runs = [{"task": "hopper", "protocol": pr, "actions": ac, "demos": n, "seed": s,
             "normalized_score": x, "best_step": 1000 * (s + 1)}
            for (pr, ac, n), xs in scores.items() for s, x in enumerate(xs)]
    return {"settings": {"subsample": 20,
                         "gail_bc": {"steps": 20000, "batch_size": 128, "train_frac": 0.7,
                                     "eval_every": 1000}},
            "sampled_demos": {"hopper": {"normalized_score": 0.5, "return_mean": 1700.0,
                                         "length_mean": 480.0,
                                         "mean_actions_return_mean": 3350.0}},
            "runs": runs}


def test_bc_protocol_section_tables_the_variants_and_measures_the_gap_to_the_paper(tmp_path):
    ns = pv.paper_demo_counts("hopper")[:3]
    paper = {n: pv.paper_normalized("hopper", "bc", n).mean for n in ns}
    doc = _bc_doc({("ours", "mean", ns[0]): [0.2, 0.4], ("ours", "mean", ns[1]): [0.9],
                   ("gail", "mean", ns[0]): [paper[ns[0]] + 0.01],
                   ("gail", "mean", ns[1]): [paper[ns[1]] - 0.02],
                   ("gail", "mean", ns[2]): [paper[ns[2]] + 0.5],
                   ("gail", "sampled", ns[0]): [0.0]})
    text = "\n".join(rp.bc_protocol_section(doc, tmp_path, f))
    row = next(ln for ln in text.splitlines() if ln.startswith(f"| {ns[0]} |"))
    assert f"| {f(paper[ns[0]])} | 0.300 ± 0.100 (2) |" in row
    assert row.endswith(f"| {f(paper[ns[0]] + 0.01)} ± 0.000 (1) | 0.000 ± 0.000 (1) |")
    assert "ours, sampled actions" not in text  # never ran: no column
    cands = {"ours, mean actions": abs(0.3 - paper[ns[0]]), "GAIL's BC, mean actions": 0.01,
             "GAIL's BC, sampled actions": abs(0.0 - paper[ns[0]])}
    name = min(cands, key=cands.get)
    assert f"N = {ns[0]} {name} ({f(cands[name])} away)" in text
    assert f"N = {ns[2]} GAIL's BC, mean actions ({f(0.5)} away)" in text
    # within AGREE_TOL from the smallest N on, then the first N where it is not
    assert (f"GAIL's BC, mean actions is within {rp.AGREE_TOL} of the paper at N = {ns[0]}, {ns[1]} "
            f"(largest distance {f(0.02)}); not at N = {ns[2]} ({f(paper[ns[2]] + 0.5)} against "
            f"{f(paper[ns[2]])}).") in text
    assert "Ours, mean actions is within" not in text  # 0.3 is not within 0.1 of the paper
    assert "median Adam step of 20,000 (range): mean actions 1,000 (1,000–1,000)" in text


def test_bc_protocol_section_compares_the_rerun_with_the_grid_runs(tmp_path):
    d = tmp_path / "reduced_runs" / "hopper__bc__d1__s0__abc"
    d.mkdir(parents=True)
    (d / "results.json").write_text(json.dumps({"demos": 1, "seed": 0,
                                                "normalized_score": 0.25}))
    doc = _bc_doc({("ours", "mean", 1): [0.2]})
    text = "\n".join(rp.bc_protocol_section(doc, tmp_path, f))
    assert "The 1 runs of (ours, mean actions) re-run" in text
    assert f"largest difference {f(0.05)}" in text
    assert rp.bc_protocol_section(None, tmp_path, f) == []


def test_bc_protocol_section_states_the_effect_of_label_noise_at_every_common_n(tmp_path):
    doc = _bc_doc({(pr, a, n): [x] for pr in ("ours", "gail") for a, x in
                   (("mean", 0.9), ("noisy", 0.1)) for n in (4, 10)}
                  | {("ours", "mean", 25): [0.95]})  # N = 25 lacks the noisy cells
    text = "\n".join(rp.bc_protocol_section(doc, tmp_path, f))
    p4, p10 = (f(pv.paper_normalized("hopper", "bc", n).mean) for n in (4, 10))
    assert ("Label noise alone (the same states and pairs), mean actions → noisy labels: "
            f"N = 4: ours 0.900 → 0.100, GAIL's 0.900 → 0.100 (paper {p4}); "
            f"N = 10: ours 0.900 → 0.100, GAIL's 0.900 → 0.100 (paper {p10}).") in text


def test_bc_protocol_section_names_the_nearest_variant_at_every_n(tmp_path):
    ns = pv.paper_demo_counts("hopper")
    paper = {n: pv.paper_normalized("hopper", "bc", n).mean for n in ns}
    doc = _bc_doc({("ours", "mean", n): [paper[n] + 0.3] for n in ns[:-1]}
                  | {("ours", "sampled", n): [paper[n] - 0.05] for n in ns})
    text = "\n".join(rp.bc_protocol_section(doc, tmp_path, f))
    assert "Nearest to the paper's BC: " + "; ".join(
        f"N = {n} ours, sampled actions ({f(0.05)} away)" for n in ns) + "." in text
    assert (f"Ours, sampled actions is within {rp.AGREE_TOL} of the paper at N = "
            + ", ".join(map(str, ns)) + f" (largest distance {f(0.05)}).") in text


def test_bc_protocol_section_lists_agreement_at_non_adjacent_n(tmp_path):
    ns = pv.paper_demo_counts("hopper")[:3]
    paper = {n: pv.paper_normalized("hopper", "bc", n).mean for n in ns}
    doc = _bc_doc({("gail", "mean", ns[0]): [paper[ns[0]]], ("gail", "mean", ns[1]): [0.9],
                   ("gail", "mean", ns[2]): [paper[ns[2]] + 0.05]})
    text = "\n".join(rp.bc_protocol_section(doc, tmp_path, f))
    assert (f"GAIL's BC, mean actions is within {rp.AGREE_TOL} of the paper at N = {ns[0]}, {ns[2]} "
            f"(largest distance {f(0.05)}); not at N = {ns[1]} (0.900 against {f(paper[ns[1]])}).") in text


def test_a_sweep_row_on_other_demonstrations_is_not_a_default_cell():
    # continuous.sweep tables demo_file / reward_from whenever set (DATA_COLUMNS)
    from continuous.sweep import COLUMNS

    cols = [*COLUMNS[:6], "demo_file", *COLUMNS[6:]]
    base = dict.fromkeys(cols)
    doc = {"sweep": "s.toml", "columns": cols, "rows": [
        {**base, "task": "hopper", "algo": "bc", "demos": 1, "seed": 0, "demo_subsample": 1,
         "steps": 0, "normalized_score": 0.5, "status": "ok", "demo_file": "x/demos.npz"}]}
    (row,) = rp.read_runs(doc)
    assert row["settings"] == 'demo_file="x/demos.npz"'


def test_bc_protocol_section_quotes_the_all_pairs_runs_on_the_noisy_labels(tmp_path):
    from continuous.sweep import COLUMNS

    cols = [*COLUMNS[:6], "demo_file", *COLUMNS[6:]]
    rows = [{**dict.fromkeys(cols), "task": "hopper", "algo": "bc", "demos": n, "seed": s,
             "demo_subsample": 1, "steps": 0, "normalized_score": x, "status": "ok",
             "demo_file": demo}
            for demo in ("benchmarks/data/hopper_noisy_labels/demos.npz", "other/demos.npz")
            for n, xs in ((1, (0.05, 0.03)), (25, (0.8, 0.9))) for s, x in enumerate(xs)]
    (tmp_path / "noisy.json").write_text(json.dumps({"sweep": "s.toml", "columns": cols,
                                                     "rows": rows}))
    text = "\n".join(rp.bc_protocol_section(_bc_doc({("ours", "noisy", 1): [0.0]}), tmp_path, f))
    p25 = f(pv.paper_normalized("hopper", "bc", 25).mean)
    assert ("With every pair of the same noisy-label trajectories (k = 1, `noisy.json`), ours: "
            f"N = 1 {f(0.04)} ± {f(0.01)} (2)") in text
    assert f"N = 25 {f(0.85)} ± {f(0.05)} (2) (paper, ~50 pairs: {p25})." in text


def test_late_trend_tells_a_rising_run_from_a_levelled_one(tmp_path):
    """The trend is computed from the metrics file: returns climbing to the end are 'rising',
    returns that levelled off are not, a run without training returns (BC) has no trend, and a
    cell counts its seeds from the committed run directories of its sweep table."""
    def write(name, rets):
        d = tmp_path / "sweep_runs" / name
        d.mkdir(parents=True)
        (d / "metrics.jsonl").write_text("".join(
            json.dumps({"iteration": i, "train/episode_return": r}) + "\n"
            for i, r in enumerate(rets)) + '{"torn": ')
        return d / "metrics.jsonl"

    up = write("up", [float(i) for i in range(100)])
    flat = write("flat", [min(i, 50.0) for i in range(100)])
    bc = write("bc", [1.0] * 5)
    # last tenth 90..99 (mean 94.5) against 80..89 (84.5): +11.8%
    assert rp.late_trend(up) == pytest.approx((94.5 - 84.5) / 84.5)
    assert rp.late_trend(flat) == 0.0 and rp.late_trend(bc) is None
    cell = rp.OurCell("hopper", "wail", 1, 1, "", "sweep.json", (0.1, 0.2, 0.3), 10,
                      (up, flat, bc))
    assert rp.still_rising(cell) == (1, 2)
    table = {"columns": ["task", "algo", "demos", "seed", "steps", "normalized_score", "status",
                         "run_dir"],
             "rows": [{"task": "hopper", "algo": "wail", "demos": 1, "seed": s, "steps": 10,
                       "normalized_score": 0.1, "status": "ok", "run_dir": f"runs/{n}"}
                      for s, n in enumerate(("up", "flat", "missing"))]}
    (tmp_path / "sweep.json").write_text(json.dumps(table))
    (c,) = rp.collect(tmp_path)
    assert [p.parent.name for p in c.metrics] == ["up", "flat"]


def test_surface_comparison_keeps_the_grids_apart():
    """Seed 0 of two grids (two policy steps) is two pairs, not one overwritten by the other."""
    def run(algo, p95, folder):
        return {"algo": algo, "demos": 1, "env_id": "Hopper-v5", "demo_subsample": 20, "seed": 0,
                "run_dir": f"benchmarks/results/{folder}/hopper__{algo}__d1__s0__x",
                "lipschitz_scaled": {"p95": p95}}
    lines = rp.surface_comparison([run("wail", 0.1, "a_runs"), run("gail", 0.3, "a_runs"),
                                   run("wail", 0.5, "b_runs"), run("gail", 0.2, "b_runs")], f)
    assert len(lines) == 2
    assert "runs of `a_runs`" in lines[0] and "WAIL's surface is the smoother" in lines[0]
    assert "runs of `b_runs`" in lines[1] and "GAIL's surface is the smoother" in lines[1]


def test_surface_scale_check_counts_the_pairs_on_the_rewards_own_scales():
    """Seed 0: WAIL smaller slopes (1 < 3) on a narrower range; seed 1: larger slopes (4 > 2) on
    a wider range (its [0, 1] number may still be the lower); the standardised plane repeats
    seed 0 and is not counted twice; a Walker2d pair counts under its own task."""
    def run(algo, seed, p95, lo, hi, env="Humanoid-v5", pca="raw"):
        return {"algo": algo, "demos": 1, "env_id": env, "demo_subsample": 20, "seed": seed,
                "pca": pca, "run_dir": f"g_runs/{env}_{algo}_{seed}",
                "lipschitz": {"p95": p95}, "lipschitz_scaled": {"p95": p95 / (hi - lo)},
                "board_reward_min": lo, "board_reward_max": hi}
    runs = [run("wail", 0, 1.0, 0, 5), run("gail", 0, 3.0, 0, 10),
            run("wail", 1, 4.0, -10, 10), run("gail", 1, 2.0, 0, 5),
            run("wail", 0, 1.0, 0, 5, pca="standardised"), run("gail", 0, 3.0, 0, 10, pca="standardised"),
            run("wail", 0, 1.0, 0, 1, env="Walker2d-v5"), run("gail", 0, 2.0, 0, 1, env="Walker2d-v5")]
    text = rp.surface_scale_check(runs)
    assert "WAIL's is the lower in 2 of 3 pairs (Humanoid 1 of 2, Walker2d 1 of 1)" in text
    assert "wider in 1 of 3" in text
    assert rp.surface_scale_check([run("wail", 0, 1.0, 0, 1)]) is None
