"""``python -m continuous.demos``: convert demonstrations between this project's ``.npz``
format (:mod:`continuous.demos.files`) and local Minari datasets (:mod:`continuous.demos.minari`),
compact them into a replay file (:mod:`continuous.demos.replay`), or record them anew from a
task's shipped expert::

    python -m continuous.demos from-minari NAME_OR_PATH --out demos.npz [--env NAME]
    python -m continuous.demos to-minari (--env NAME | --demo-file FILE) [--dataset-id ID]
    python -m continuous.demos compact DEMOS.npz [--seed 4000000] [--out DEMOS.replay.npz]
    python -m continuous.demos from-expert --env NAME --out demos.npz [--n 25] [--seed 4000000]

Bad input ends with one ``error: ...`` line and exit code 2.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from continuous._io import CLIParser, file_sha256, read_json
from continuous.demos.dataset import save_demos
from continuous.demos.files import DEMO_SEED, expert_demos, load_demos, shipped_demos_path
from continuous.demos.minari import demos_from_minari, demos_to_minari
from continuous.demos.replay import save_replay_demos
from continuous.envs import short_name


def main(argv=None) -> None:
    """``python -m continuous.demos``: convert demonstrations from and to Minari, compact them
    into a replay file, regenerate them from a shipped expert."""
    p = CLIParser(prog="python -m continuous.demos",
                                description="Convert demonstrations between this project's "
                                            ".npz format and local Minari datasets, write a "
                                            "compact replay file (seeds + actions), or record "
                                            "them anew from a task's shipped expert.")
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compact", help="write a demos .npz as a replay file (reset seeds and "
                                       "actions; checked by replaying before it is written)")
    c.add_argument("demo_file", help="the demos .npz to compact")
    c.add_argument("--seed", type=int, default=DEMO_SEED,
                   help=f"reset seed of trajectory 0; trajectory k: seed + k (default "
                        f"{DEMO_SEED}, the exporters' seed)")
    c.add_argument("--out", default=None, help="default: demos.replay.npz next to demo_file")
    e = sub.add_parser("from-expert", help="record demonstrations of a task's shipped expert "
                                           "(deterministic actions), as the exporters do")
    e.add_argument("--env", required=True)
    e.add_argument("--out", required=True, help="the .npz file to write")
    e.add_argument("--n", type=int, default=25, help="trajectories (default 25)")
    e.add_argument("--seed", type=int, default=DEMO_SEED,
                   help=f"reset seed of trajectory 0 (default {DEMO_SEED})")
    f = sub.add_parser("from-minari", help="write a local Minari dataset as a demos .npz")
    f.add_argument("dataset", metavar="NAME_OR_PATH",
                   help="dataset id in $MINARI_DATASETS_PATH, or a dataset directory")
    f.add_argument("--out", required=True, help="the .npz file to write")
    f.add_argument("--env", default=None, help="task to check against (default: the "
                                               "dataset's environment)")
    f.add_argument("--episodes", type=int, default=None, help="first N episodes only")
    t = sub.add_parser("to-minari", help="write demonstrations as a local Minari dataset")
    t.add_argument("--env", default=None, help="export the shipped demos of this task")
    t.add_argument("--demo-file", default=None, help="export this .npz instead")
    t.add_argument("--dataset-id", default=None,
                   help="Minari id (default wail-ref/{env}/expert-v0)")
    a = p.parse_args(argv)
    try:
        if a.cmd == "compact":
            src = Path(a.demo_file)
            demos = load_demos(src)
            out = Path(a.out) if a.out else src.parent / "demos.replay.npz"
            save_replay_demos(demos, a.seed + np.arange(demos.n_trajectories), out,
                              source_sha256=file_sha256(src))
            print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB, {src} is "
                  f"{src.stat().st_size / 1e6:.2f} MB): {demos.n_trajectories} trajectories "
                  f"of {demos.env_id}, replay checked")
        elif a.cmd == "from-expert":
            demos = expert_demos(a.env, a.n, a.seed)
            save_demos(demos, a.out)
            print(f"wrote {demos.n_trajectories} trajectories ({demos.observations.shape[0]} "
                  f"steps, mean return {float(np.mean(demos.returns)):.1f}) of the shipped "
                  f"{demos.env_id} expert to {a.out}")
        elif a.cmd == "from-minari":
            demos = demos_from_minari(a.dataset, a.env, a.episodes)
            save_demos(demos, a.out)
            print(f"wrote {demos.n_trajectories} trajectories ({demos.observations.shape[0]} "
                  f"steps) of {demos.env_id} to {a.out}")
        else:
            if (a.env is None) == (a.demo_file is None):
                raise ValueError("give exactly one of --env (shipped demos) and --demo-file")
            path = Path(a.demo_file) if a.demo_file else shipped_demos_path(a.env)
            demos = load_demos(path, a.env)
            stats_path = path.parent / "stats.json"
            stats = None
            if stats_path.is_file():
                s = read_json(stats_path, "stats")
                stats = s if s.get("env_id") == demos.env_id else None
            dataset_id = a.dataset_id or f"wail-ref/{short_name(demos.env_id)}/expert-v0"
            where = demos_to_minari(demos, dataset_id, stats)
            print(f"wrote {demos.n_trajectories} trajectories of {demos.env_id} as Minari "
                  f"dataset {dataset_id} ({where})")
    except (ValueError, OSError, ImportError) as e:
        print("error: " + " ".join(str(e).split("\n")), file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
