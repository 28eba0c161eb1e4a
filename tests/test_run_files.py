"""The one reader of run files (``continuous._io.read_json`` / ``read_jsonl`` / ``read_torch``):
every defect (missing, empty, truncated, not JSON, not a checkpoint, wrong type, missing keys)
is one ``ValueError`` / ``FileNotFoundError`` line that names the option and the file; and every
command line of ``continuous`` answers a usage error with the error line and a pointer to
``--help`` (:class:`continuous._io.CLIParser`)."""

from __future__ import annotations

import importlib
import json
import re

import pytest
import torch

from continuous._io import CLIParser, read_json, read_jsonl, read_torch

GOOD = {"config": {"env": "cartpole"}, "eval_return_mean": 1.5}
TEXT = json.dumps(GOOD, indent=2)

BAD_JSON = [
    ("missing", None, FileNotFoundError, r"^results: .*f\.json does not exist$"),
    ("empty", b"", ValueError, r"^results: .*f\.json is empty \(0 bytes\), not a JSON document$"),
    ("blank", b" \n", ValueError, r"^results: .*f\.json is empty \(2 bytes\)"),
    ("truncated", TEXT[:22].encode(), ValueError,
     r"^results: .*f\.json is not valid JSON: truncated \(the text ends inside the document\), "
     r"Unterminated string starting at \(line 3, column 5\)$"),
    ("cut-after-a-value", TEXT[:32].encode(), ValueError,
     r"^results: .*f\.json is not valid JSON: truncated"),
    ("cut-inside-a-literal", b'{"config": {"env": "cartpole",\n  "reward_from": nu', ValueError,
     r"^results: .*f\.json is not valid JSON: truncated \(the text ends inside the document\), "
     r"Expecting value \(line 2, column 18\)$"),
    ("mistake-above-the-end", b'{"config": {"env" "cartpole"},\n "x": 1\n}', ValueError,
     r"^results: .*f\.json is not valid JSON: Expecting ':' delimiter"),
    ("not-json", b"key = 1\n", ValueError,
     r"^results: .*f\.json is not valid JSON: Expecting value \(line 1, column 1\)$"),
    ("binary", b"\xff\xfe\x00garbage", ValueError,
     r"^results: .*f\.json is not a JSON text file \(not UTF-8 at byte 0\)"),
    ("list", b"[1, 2]", ValueError, r"^results: .*f\.json holds a JSON list, not a JSON object$"),
    ("no-key", b'{"other": 1}', ValueError, r"^results: .*f\.json has no 'config' key$"),
]


@pytest.mark.parametrize("content,exc,msg", [c[1:] for c in BAD_JSON],
                         ids=[c[0] for c in BAD_JSON])
def test_read_json_names_the_file_and_the_defect(tmp_path, content, exc, msg):
    p = tmp_path / "f.json"
    if content is not None:
        p.write_bytes(content)
    with pytest.raises(exc) as info:
        read_json(p, "results", require=("config",))
    assert type(info.value) is exc
    assert re.search(msg, str(info.value)), str(info.value)
    assert "\n" not in str(info.value)


def test_read_json_accepts_good_files(tmp_path):
    p = tmp_path / "f.json"
    p.write_text(TEXT)
    assert read_json(p, "results", require=("config",)) == GOOD
    p.write_text("[1, 2]")
    assert read_json(p, "x", expect=list) == [1, 2]
    assert read_json(p, "x", expect=None) == [1, 2]
    with pytest.raises(FileNotFoundError, match=r"^x: .* is not a file"):
        read_json(tmp_path, "x")


def test_read_jsonl_torn_last_line_and_malformed_middle_line(tmp_path, capsys):
    p = tmp_path / "metrics.jsonl"
    p.write_text('{"iteration": 1}\n\n{"iteration": 2}\n{"iterat')
    assert read_jsonl(p, "RUN_DIR") == [{"iteration": 1}, {"iteration": 2}]
    assert "line 4: skipped a torn last line (8 characters" in capsys.readouterr().err
    assert read_jsonl(p, "RUN_DIR", torn_last="drop") == [{"iteration": 1}, {"iteration": 2}]
    assert capsys.readouterr().err == ""
    with pytest.raises(ValueError, match=r"^RUN_DIR: .*metrics\.jsonl, line 4: not a JSON record "
                                         r"\(Unterminated string"):
        read_jsonl(p, "RUN_DIR", torn_last="error")
    p.write_text('{"iteration": 1}\n[3]\n{"iteration": 2}\n')
    with pytest.raises(ValueError, match=r"line 2: not a JSON record \(a JSON list, not an "
                                         r"object\)"):
        read_jsonl(p, "RUN_DIR")
    with pytest.raises(FileNotFoundError, match=r"^RUN_DIR: .*nope\.jsonl does not exist"):
        read_jsonl(tmp_path / "nope.jsonl", "RUN_DIR")


def test_read_torch_names_the_file_and_the_defect(tmp_path):
    p = tmp_path / "final_model.pt"
    torch.save({"algo": "wail", "policy": {}}, p)
    assert read_torch(p, "reward_from", require=("algo",))["algo"] == "wail"
    whole = p.read_bytes()
    cases = [
        (whole[: len(whole) // 2], r"is not a readable checkpoint \(truncated, or not written "
                                   r"by torch\.save; \w+Error: "),
        (b"", r"is empty \(0 bytes\), not a torch checkpoint$"),
        (b"{}", r"is not a readable checkpoint"),
    ]
    for content, msg in cases:
        p.write_bytes(content)
        with pytest.raises(ValueError, match=r"^reward_from: .*final_model\.pt " + msg):
            read_torch(p, "reward_from")
    torch.save([1, 2], p)
    with pytest.raises(ValueError, match=r"holds a list, not a checkpoint dict"):
        read_torch(p, "reward_from", require=("algo",))
    torch.save({"policy": {}}, p)
    with pytest.raises(ValueError, match=r"lacks the keys \['algo'\] of this kind of checkpoint"):
        read_torch(p, "reward_from", require=("algo",))
    with pytest.raises(FileNotFoundError, match=r"^reward_from: .*none\.pt does not exist"):
        read_torch(tmp_path / "none.pt", "reward_from")


# ---------------------------------------------------------------------------- usage errors
CLIS = [
    ("continuous.train", [], "python -m continuous.train"),
    ("continuous.sweep", ["x.toml"], "python -m continuous.sweep"),
    ("continuous.plot", ["run"], "python -m continuous.plot"),
    ("continuous.plot", ["reward-surface", "run"], "python -m continuous.plot reward-surface"),
    # an unknown option is the main parser's error, also after a subcommand
    ("continuous.demos.__main__", ["compact", "d.npz"], "python -m continuous.demos"),
    ("continuous.expert", [], "python -m continuous.expert"),
    ("continuous.expert", ["--learner", "sac"], "python -m continuous.expert --learner sac"),
    ("continuous.finite_env", [], "python -m continuous.finite_env"),
]


@pytest.mark.parametrize("module,argv,prog", CLIS, ids=[" ".join([c[0], *c[1]]) for c in CLIS])
def test_every_cli_prints_the_error_line_and_a_pointer_to_help(capsys, module, argv, prog):
    main = importlib.import_module(module).main
    with pytest.raises(SystemExit) as e:
        main([*argv, "--stepz", "10"])
    assert e.value.code == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines == [f"{prog}: error: unrecognized arguments: --stepz 10",
                     f"see '{prog} --help'"], lines


def test_cli_parser_error_is_one_line(capsys):
    p = CLIParser(prog="prog")
    p.add_argument("--n", type=int)
    with pytest.raises(SystemExit) as e:
        p.parse_args(["--n", "1e5"])
    assert e.value.code == 2
    assert capsys.readouterr().err == ("prog: error: argument --n: invalid int value: '1e5'\n"
                                       "see 'prog --help'\n")
