"""Check that re-running benchmark runs reproduces the committed summary, run by run.

Run from the repository root after re-running some runs of
``benchmarks.bench_continuous_imitation`` (their small files are copied to
``benchmarks/results/bench_continuous_imitation_runs/``)::

    python -m benchmarks.check_reproduction [--name bench_continuous_imitation]

For every re-run directory, the committed summary's entry with the same algorithm and seed is
looked up and the final evaluation (50-episode mean and std of the return, mean episode length,
normalized score) is compared. Writes ``benchmarks/results/{name}_repro.json``.
Wall times are not compared (they depend on the machine's load).
"""

from __future__ import annotations

import argparse
import json

from benchmarks._machine import RESULTS_DIR, write_result

KEYS = ("eval_return_mean", "eval_return_std", "eval_length_mean", "normalized_score", "steps")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--name", default="bench_continuous_imitation")
    a = p.parse_args(argv)
    summary = json.loads((RESULTS_DIR / f"{a.name}.json").read_text())
    committed = {(r["algo"], r["seed"]): r for r in summary["runs"]}
    rows = []
    for res_file in sorted((RESULTS_DIR / f"{a.name}_runs").glob("*/results.json")):
        res = json.loads(res_file.read_text())
        ref = committed.get((res["algo"], res["seed"]))
        if ref is None:
            continue
        diff = {k: abs(float(res[k]) - float(ref[k])) for k in KEYS}
        rows.append({"run_dir": res_file.parent.name, "algo": res["algo"], "seed": res["seed"],
                     "rerun": {k: res[k] for k in KEYS}, "committed": {k: ref[k] for k in KEYS},
                     "abs_diff": diff, "identical": all(v == 0 for v in diff.values()),
                     "rerun_wall_time_s": res["wall_time_s"],
                     "committed_wall_time_s": ref["wall_time_s"]})
    out = write_result(f"{a.name}_repro", {
        "summary_file": f"{a.name}.json", "summary_date": summary["machine"]["date"],
        "compared": rows, "all_identical": bool(rows) and all(r["identical"] for r in rows)})
    print(out)
    for r in rows:
        print(r["algo"], r["seed"], "identical" if r["identical"] else r["abs_diff"])


if __name__ == "__main__":
    main()
