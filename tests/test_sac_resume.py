"""``studies.sac_resume`` (the windows around each resume of a SAC expert run) and
``report.results_experts`` (its subsection of docs/results/experts.md), on a synthetic log whose windows are
counted by hand."""

import json

import pytest
import torch

from report._format import f, todo
from report.results_experts import sac_resume_section
from studies import sac_resume


def _row(steps, ev, tr, phase="train"):
    return {"steps": steps, "phase": phase, "eval/return_mean": ev, "eval/length_mean": 100.0,
            "train/episode_return": tr}


# evaluations every 10 steps; resume 1 at step 35 refills 20 (rows 40, 50 are refill rows),
# resume 2 at step 75 with the buffer restored (no refill)
LOG = ([_row(s, float(s), float(s) + 1) for s in (10, 20, 30)]
       + [_row(s, 1000.0 + s, 0.0, "refill") for s in (40, 50)]
       + [_row(s, float(-s), float(-s) - 1) for s in (60, 70)]
       + [_row(s, 2.0 * s, 3.0) for s in (80, 90, 100, 110)])
RESUMES = [{"at_step": 35, "refill_steps": 20, "gradient_updates": 5},
           {"at_step": 75, "refill_steps": 0, "replay_buffer": "restored"}]


def test_windows_are_the_rows_before_the_resume_and_after_its_refill():
    first, second = sac_resume.resume_windows(LOG, RESUMES, window=30)
    # before resume 1: rows in (5, 35]; after: (55, 85] cut at the next resume (75)
    assert [e[0] for e in first["before"]["evals"]] == [10, 20, 30]
    assert first["before"]["eval_mean"] == pytest.approx(20.0)
    assert first["before"]["train_return_last"] == 31.0
    assert [e[0] for e in first["after"]["evals"]] == [60, 70]
    assert first["after"]["eval_mean"] == pytest.approx(-65.0)
    assert first["after_cut_by_next_resume"] is True
    assert [e[0] for e in first["during_refill"]["evals"]] == [40, 50]
    assert first["replay_buffer"] == "refilled (before replay_buffer.pkl existed)"
    # resume 2: before (45, 75] without the refill rows; after (75, 105]
    assert [e[0] for e in second["before"]["evals"]] == [60, 70]
    assert [e[0] for e in second["after"]["evals"]] == [80, 90, 100]
    assert second["after"]["train_return_last"] == 3.0
    assert second["replay_buffer"] == "restored" and second["during_refill"]["evals"] == []
    assert second["after_cut_by_next_resume"] is False


def test_regained_counts_from_the_fall_back_to_the_return_at_the_resume():
    first, second = sac_resume.resume_windows(LOG, RESUMES, window=30)
    assert first["regained_train_return_after"] is None  # fell to -61, the next resume came first
    assert second["regained_train_return_after"] == 0  # 3.0 never below -71
    # at the resume 5; after the refill (to 15) 6 (the refill's episodes), 1, 4, 6: back at 40
    log = [_row(10, 0.0, 5.0)] + [_row(s, 0.0, v) for s, v in ((20, 6.0), (30, 1.0), (35, 4.0),
                                                                 (40, 6.0))]
    (r,) = sac_resume.resume_windows(log, [{"at_step": 10, "refill_steps": 5}], window=10)
    assert r["regained_train_return_after"] == 40 - 15


def test_cli_merges_with_the_entries_already_measured(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    torch.save({"learner": "sac", "env_id": "Ant-v5", "num_timesteps": 110, "resumes": RESUMES},
               run / "checkpoint.pt")
    (run / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in LOG))
    out = tmp_path / "sac_resume.json"
    kept = {"env_id": "Humanoid-v5", "at_step": 7, "refill_steps": 3, "window": 30}
    replaced = {"env_id": "Ant-v5", "at_step": 35, "refill_steps": 20, "window": 1}
    # the same resume point refilled another way (another run directory): a separate entry
    other = {"env_id": "Ant-v5", "at_step": 35, "refill_steps": 20, "window": 1,
             "refill_actions": "uniform random"}
    out.write_text(json.dumps({"resumes": [replaced, kept, other]}))
    sac_resume.main([str(run), "--window", "30", "--out", str(out)])
    got = json.loads(out.read_text())["resumes"]
    assert [(r["env_id"], r["at_step"]) for r in got] == [("Ant-v5", 35), ("Ant-v5", 35),
                                                         ("Ant-v5", 75), ("Humanoid-v5", 7)]
    assert got[0]["window"] == 30 and got[0]["run_steps"] == 110 and got[0]["refill_actions"] == "policy"
    assert got[1] == other and got[3] == kept


@pytest.mark.parametrize("argv, msg", [(["--window", "0"], "--window must be >= 1"),
                                       ([], "No such file")])
def test_cli_errors(tmp_path, capsys, argv, msg):
    with pytest.raises(SystemExit) as e:
        sac_resume.main([str(tmp_path / "nothing"), "--out", str(tmp_path / "o.json"), *argv])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and msg in err


def test_section_quotes_the_file():
    recs = sac_resume.resume_windows(LOG, RESUMES, window=30)
    for r in recs:
        r |= {"env_id": "Ant-v5", "window": 30}
    recs[0]["during_refill"]["evals"] *= 3  # six refill evaluations: the noise sentence
    text = "\n".join(sac_resume_section({"resumes": recs}, f, todo))
    assert "| Ant-v5 | 35 | refilled (before replay_buffer.pkl existed), 20 refill steps of the policy | 30 | " \
           "10, 20, 30 (mean 20) | -60, -70 (mean -65) (cut by the next resume) | 31 → -71 | " \
           "not within the run |" in text
    assert "evaluated 6 times there and scored 1040 to 1050 (mean 1045)" in text
    assert "TODO" in "\n".join(sac_resume_section(None, f, todo))
