"""The README's quick start says what its main command gives: that sentence must stay true.

The score and times it quotes are read back from the committed grid it names, and that grid's
run of the default seed must have the configuration the main command builds (up to where the
run is written and whether it shows a progress bar), so a change of defaults that leaves the
README describing another configuration fails here.
"""
from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

from continuous.config import TrainConfig
from continuous.train import build_parser, dataclass_from_args

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
RESULTS = ROOT / "benchmarks" / "results"


def _main_command() -> list[str]:
    block = README.split("<!-- main-command:start -->")[1].split("<!-- main-command:end -->")[0]
    line = next(ln for ln in block.splitlines() if "continuous.train" in ln)
    return line.split("python -m continuous.train", 1)[1].split()


def _main_config() -> dict:
    return dataclasses.asdict(dataclass_from_args(TrainConfig, build_parser().parse_args(
        _main_command())))


def _quoted_cell() -> tuple[str, list[dict]]:
    """The grid the README names for the main command, and the rows of its cell (the main
    command's learner, demonstrations and pairs)."""
    grid = re.search(r"`benchmarks/results/([\w.]+\.json)`, the cell \"Hopper, WAIL\"", README)
    assert grid, "README: the main command's paragraph names no grid cell"
    cfg = _main_config()
    rows = json.loads((RESULTS / grid.group(1)).read_text())["rows"]
    cell = [r for r in rows if (r["task"], r["algo"], r["demos"], r.get("demo_subsample", 1))
            == ("hopper", cfg["algo"], cfg["demos"], cfg["demo_subsample"])]
    assert cell, f"README: {grid.group(1)} has no cell of the main command's learner and pairs"
    return grid.group(1), cell


def test_the_main_commands_quoted_run_has_its_configuration():
    name, cell = _quoted_cell()
    (row,) = [r for r in cell if r["seed"] == 0]
    folder = name.removesuffix(".json") + "_runs"
    stored = json.loads((RESULTS / folder / Path(row["run_dir"]).name / "config.json")
                        .read_text())["config"]
    cfg = _main_config()
    differ = {k for k in set(cfg) | set(stored) if cfg.get(k) != stored.get(k)}
    assert differ <= {"out", "progress"}, f"README quotes a run of another configuration: {differ}"


def test_the_quoted_score_and_times_are_the_grids():
    _, cell = _quoted_cell()
    (row,) = [r for r in cell if r["seed"] == 0]
    seed0 = re.search(r"(\d\.\d{3}) with the default seed 0", README)
    assert seed0 and float(seed0.group(1)) == round(row["normalized_score"], 3)
    others = sorted(round(r["normalized_score"], 3) for r in cell if r["seed"] != 0)
    rest = re.search(r"(\d\.\d{3})–(\d\.\d{3}) with seeds 1–(\d)", README)
    assert rest and [float(rest.group(1)), float(rest.group(2))] == [others[0], others[-1]]
    assert int(rest.group(3)) == len(others)
    times = re.search(r"\((\d+)–(\d+) s measured", README)
    walls = [round(r["wall_time_s"]) for r in cell]
    assert times and [int(times.group(1)), int(times.group(2))] == [min(walls), max(walls)]
