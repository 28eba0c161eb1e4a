"""Training curves and reward surfaces of runs.

``python -m continuous.plot RUN_DIR... [--out curves.png] [--group]``: one panel per metric
(true episode return during training, monitoring evaluations, the WAIL dual objective / GAIL
discriminator loss / BC loss, policy entropy), x axis = environment steps. BC uses no
environment steps: next to other runs its final evaluation is drawn as a dashed level, alone its
curves are against iterations. Each run is one colour, labelled by its directory name.

``python -m continuous.plot reward-surface RUN_DIR... [--out reward_surface.png]``: the learned
reward of WAIL / GAIL runs on the 2-D PCA plane of the expert's state-actions (the paper's
Fig. 3 method, :func:`reward_surface`), each panel with an empirical Lipschitz constant of the
reward along random expert-to-policy segments (:func:`segment_lipschitz`); the numbers go to a
JSON file (``--json PATH``, default beside the PNG).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from continuous._io import CLIParser, read_json, read_metrics
from continuous.config import stored_config
from continuous.demos.dataset import Demonstrations, subsample_demos
from continuous.demos.files import load_demos, shipped_demos_path
from continuous.envs import env_spec

# the run's learned reward (one reader of final_model.pt), re-exported where the notebooks
# import it from
from continuous.rewards import LearnedReward, sa_features
from continuous.runs import load_final_policy

PANELS = (
    ("train/episode_return", "true episode return (monitoring)"),
    ("eval/return_mean", "deterministic evaluation return"),
    ("wail/dual_objective", "WAIL regularised OT dual (W estimate)"),
    ("gail/disc_loss", "GAIL discriminator loss"),
    ("bc/loss", "BC negative log-likelihood"),
    ("trpo/entropy", "policy entropy"),
)


def save_figure(fig, out: str | Path) -> Path:
    """Lay out, write ``fig`` as a PNG to ``out`` (parents created), close it."""
    import matplotlib.pyplot as plt  # lazy: matplotlib loads only when a figure is drawn

    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_runs(run_dirs: list[str | Path], out: str | Path) -> Path:
    """Draw the panels that at least one run has, save a PNG to ``out``, return its path."""
    import matplotlib  # lazy: matplotlib loads only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after choosing the Agg backend

    runs = {Path(d).name: read_metrics(d) for d in run_dirs}
    present = [(k, t) for k, t in PANELS
               if any(any(r.get(k) is not None for r in recs) for recs in runs.values())]
    if not present:
        raise ValueError("none of the runs has a plottable metric")
    fig, axes = plt.subplots(1, len(present), figsize=(4.5 * len(present), 3.6), squeeze=False)
    colors = {name: f"C{i % 10}" for i, name in enumerate(runs)}
    present_x = [n for n, recs in runs.items() if any(r.get("steps") for r in recs)]
    for ax, (key, title) in zip(axes[0], present, strict=True):
        for name, recs in runs.items():
            env_free = all(not r.get("steps") for r in recs)  # BC: no environment steps
            pts = [(r["iteration"] if env_free else r["steps"], r[key])
                   for r in recs if r.get(key) is not None]
            if not pts:
                continue
            xs, ys = zip(*pts, strict=True)
            if env_free and key == "eval/return_mean" and len(present_x) > 0:
                # BC uses no environment steps: its last evaluation as a dashed level
                ax.axhline(ys[-1], color=colors[name], ls="--", lw=1.2)
            else:
                ax.plot(xs, ys, label=name, lw=1.2, color=colors[name])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("environment steps" if present_x else "iterations", fontsize=8)
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], color=c, label=n) for n, c in colors.items()]
    axes[0][0].legend(handles=handles, fontsize=6)
    return save_figure(fig, out)


def _group_name(run_dir: Path) -> str:
    """``{env}__{algo}__d{demos}`` of a run directory name (seed and time dropped)."""
    return "__".join(run_dir.name.split("__")[:3])


def plot_groups(run_dirs: list[str | Path], out: str | Path,
                keys=("eval/return_mean", "train/episode_return")) -> Path:
    """Mean +- std over seeds of each ``{env}__{algo}__d{demos}`` group, one panel per key,
    on the union grid of environment steps (linear interpolation); BC (no environment steps)
    as a dashed level: the mean of its runs' final evaluations (``results.json``)."""
    import matplotlib  # lazy: matplotlib loads only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after choosing the Agg backend

    groups: dict[str, list[list[dict]]] = {}
    finals: dict[str, list[float]] = {}
    for d in run_dirs:
        groups.setdefault(_group_name(Path(d)), []).append(read_metrics(d))
        res = Path(d) / "results.json"
        if res.exists():
            finals.setdefault(_group_name(Path(d)), []).append(
                read_json(res, "RUN_DIR", require=("eval_return_mean",))["eval_return_mean"])
    fig, axes = plt.subplots(1, len(keys), figsize=(5.5 * len(keys), 3.8), squeeze=False)
    for ax, key in zip(axes[0], keys, strict=True):
        for i, (name, runs) in enumerate(sorted(groups.items())):
            color = f"C{i % 10}"
            curves = [[(r["steps"], r[key]) for r in recs if r.get(key) is not None]
                      for recs in runs]
            curves = [c for c in curves if c]
            if not curves:
                continue
            if all(x == 0 for c in curves for x, _ in c):  # BC
                fin = finals.get(name, [])
                use_final = key == "eval/return_mean" and len(fin) == len(curves)
                level = float(np.mean(fin if use_final else [c[-1][1] for c in curves]))
                what = "final 50-episode eval" if use_final else "last value"
                ax.axhline(level, color=color, ls="--",
                           label=f"{name} (n={len(curves)}, {what})")
                continue
            grid = np.unique(np.concatenate([[x for x, _ in c] for c in curves]))
            ys = np.array([np.interp(grid, *zip(*c, strict=True)) for c in curves])
            m, sd = ys.mean(0), ys.std(0)
            ax.plot(grid, m, color=color, label=f"{name} (n={len(curves)})")
            ax.fill_between(grid, m - sd, m + sd, color=color, alpha=0.2)
        ax.set_title(dict(PANELS).get(key, key) + ": mean +- std over seeds", fontsize=9)
        ax.set_xlabel("environment steps", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return save_figure(fig, out)


#: The ``--help`` text of ``python -m continuous.plot``: its two commands.
_COMMANDS = """Training curves and reward surfaces of runs of continuous.train.

commands:
  RUN_DIR...                  training curves: one panel per metric (true return, evaluations,
                              WAIL dual / GAIL discriminator / BC loss, entropy) against
                              environment steps, one colour per run
  reward-surface RUN_DIR...   the learned reward of WAIL / GAIL runs on the PCA plane of the
                              expert's state-actions (paper Fig. 3), with an empirical
                              Lipschitz constant per run (numbers in a JSON file)"""


def main(argv=None) -> None:
    """``python -m continuous.plot``: the curves, or ``reward-surface`` (:func:`reward_surface_main`)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["reward-surface"]:
        return reward_surface_main(argv[1:])
    p = CLIParser(
        prog="python -m continuous.plot",
        usage="%(prog)s RUN_DIR... [--out PNG] [--group]\n"
              "       %(prog)s reward-surface RUN_DIR... [options]",
        description=_COMMANDS, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="The options above are the curves'; `python -m continuous.plot reward-surface "
               "--help` lists those of reward-surface.")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                   help="run directories of continuous.train (each has metrics.jsonl)")
    p.add_argument("--out", default=None,
                   help="PNG path (default: RUN_DIR/curves.png of the first run)")
    p.add_argument("--group", action="store_true",
                   help="average over seeds: one mean +- std curve per env/algo/demos")
    a = p.parse_args(argv)
    out = a.out or Path(a.run_dirs[0]) / "curves.png"
    try:
        print((plot_groups if a.group else plot_runs)(a.run_dirs, out))
    except (FileNotFoundError, ValueError) as e:  # the message names the run file
        p.exit(2, f"error: {' '.join(str(e).split())}\n")



# ---------------------------------------------------------------------------- reward surfaces
@dataclass(frozen=True)
class PCABoard:
    r"""A grid on the plane of the first two principal components of expert features.

    With :math:`\mu` the mean and :math:`V` (2, D) the top right singular vectors of the
    centred expert features :math:`X` (L, D), a plane point :math:`z` maps back to feature space
    by the inverse PCA :math:`x = z V + \mu`. With a ``scale`` :math:`(m, \sigma)` the PCA is
    of the standardised features :math:`(X - m)/\sigma` and the way back is
    :math:`x = (z V + \mu)\,\sigma + m`.

    Attributes
    ----------
    features : (n*n, D) float32 tensor, the grid points mapped back (row-major over ``g1``).
    g1, g2 : (n, n) plane coordinates of the grid (``numpy.meshgrid``).
    projected : (L, 2) the expert features projected, :math:`(X - \mu) V^\top`.
    mean : (D,) :math:`\mu`.
    components : (2, D) :math:`V`.
    explained : (2,) the fraction of the (standardised) features' variance along each component.
    standardised : whether the PCA is of standardised features.
    """

    features: torch.Tensor
    g1: np.ndarray
    g2: np.ndarray
    projected: np.ndarray
    mean: np.ndarray
    components: np.ndarray
    explained: np.ndarray | None = None
    standardised: bool = False


def pca_board(features, n: int = 80, pad: float = 0.5, scale=None, columns=None) -> PCABoard:
    """The PCA board of expert ``features`` (L, D): an ``n`` x ``n`` grid over the projected
    points' bounding box widened by ``pad`` times its size on each side (notebook 06's board).
    ``scale``: ``(mean, std)``, each (D,), to do the PCA in standardised units (e.g. the ground
    cost's); default the raw features, as the paper's Fig. 3. ``columns``: feature indices
    (e.g. a reward's ``FeatureScaler.columns``, ``TrainConfig.cost_obs_groups``): the PCA of
    these coordinates only; the components are 0 on the others, so the board holds them at the
    expert mean (default: all)."""
    feat = torch.as_tensor(np.asarray(features, dtype=np.float64))
    if feat.ndim != 2 or feat.shape[0] < 2:
        raise ValueError(f"features must be (L, D) with L >= 2, got {tuple(feat.shape)}")
    m = sd = None
    if scale is not None:
        m, sd = (torch.as_tensor(np.asarray(x, dtype=np.float64)) for x in scale)
        if m.shape != feat.shape[1:] or sd.shape != feat.shape[1:] or not bool((sd > 0).all()):
            raise ValueError(f"scale must be (mean, std) of shape ({feat.shape[1]},) with std > 0")
        feat = (feat - m) / sd
    mu = feat.mean(0)
    if columns is None:
        _, sv, vt = torch.linalg.svd(feat - mu, full_matrices=False)
        pcs = vt[:2]
    else:
        keep = torch.as_tensor(np.asarray(columns), dtype=torch.long)
        _, sv, vt = torch.linalg.svd((feat - mu)[:, keep], full_matrices=False)
        pcs = torch.zeros(min(2, vt.shape[0]), feat.shape[1], dtype=feat.dtype)
        pcs[:, keep] = vt[:2]
    if pcs.shape[0] < 2:
        raise ValueError("features must have at least 2 dimensions for a 2-D board")
    total = float((sv ** 2).sum())
    explained = (sv[:2] ** 2 / total).numpy() if total > 0 else np.zeros(2)
    proj = ((feat - mu) @ pcs.T).numpy()
    lo, hi = proj.min(0), proj.max(0)
    span = np.where(hi - lo > 0, hi - lo, 1.0)
    g1, g2 = np.meshgrid(np.linspace(lo[0] - pad * span[0], hi[0] + pad * span[0], n),
                         np.linspace(lo[1] - pad * span[1], hi[1] + pad * span[1], n))
    board = torch.from_numpy(np.stack([g1.ravel(), g2.ravel()], 1)) @ pcs + mu
    if scale is not None:
        board = board * sd + m
    return PCABoard(board.float(), g1, g2, proj, mu.numpy(), pcs.numpy(), explained,
                    scale is not None)


def reward_surface(reward: LearnedReward, board: PCABoard) -> tuple[np.ndarray, float, float]:
    """The reward on the board's grid rescaled to :math:`[0, 1]` (paper Fig. 3), (n, n), with
    the raw minimum and maximum it was rescaled by."""
    r = reward(board.features).reshape(board.g1.shape)
    lo, hi = float(r.min()), float(r.max())
    return (r - lo) / (hi - lo if hi > lo else 1.0), lo, hi


def segment_lipschitz(reward_fn, scale_fn, source: np.ndarray, target: np.ndarray,
                      n_segments: int = 256, n_points: int = 33, seed: int = 0) -> dict:
    r"""Empirical Lipschitz constant of a reward along random segments.

    Segment :math:`k` joins a random ``source`` row :math:`x_k` (e.g. an expert state-action) to
    a random ``target`` row :math:`y_k` (a policy one); at :math:`t_i = i/(n-1)` the points
    :math:`p_i = (1 - t_i) x_k + t_i y_k` give the slopes

    .. math::
        L_{k,i} = \frac{|r(p_{i+1}) - r(p_i)|}{\|\phi(p_{i+1}) - \phi(p_i)\|_2},

    :math:`\phi` = ``scale_fn`` (the standardisation of the ground cost, so that WAIL's bound
    :math:`|r(x) - r(y)| \le d(x, y)` of an unregularised Kantorovich potential reads
    :math:`L \le 1`). Returns ``max`` (over all :math:`k, i`), ``p95`` and ``median`` of the
    per-segment maxima :math:`\max_i L_{k,i}`, and the sizes used.

    Parameters
    ----------
    reward_fn : (B, D) features -> (B,) rewards.
    scale_fn : (B, D) features -> (B, D) standardised features.
    source : (n, D) and target : (m, D) features.
    """
    source, target = np.asarray(source, np.float64), np.asarray(target, np.float64)
    if source.ndim != 2 or target.ndim != 2 or source.shape[1] != target.shape[1]:
        raise ValueError(f"source and target must be (n, D) and (m, D), got {source.shape} "
                         f"and {target.shape}")
    if n_segments < 1 or n_points < 2:
        raise ValueError(f"need n_segments >= 1 and n_points >= 2, got {n_segments}, {n_points}")
    rng = np.random.default_rng(seed)
    x = source[rng.integers(source.shape[0], size=n_segments)]
    y = target[rng.integers(target.shape[0], size=n_segments)]
    t = np.linspace(0.0, 1.0, n_points)
    pts = (1 - t)[None, :, None] * x[:, None, :] + t[None, :, None] * y[:, None, :]
    flat = pts.reshape(-1, source.shape[1])
    r = np.asarray(reward_fn(flat), np.float64).reshape(n_segments, n_points)
    z = np.asarray(scale_fn(flat), np.float64).reshape(n_segments, n_points, -1)
    dist = np.linalg.norm(np.diff(z, axis=1), axis=2)
    ok = dist > 1e-12  # segments between identical points carry no slope
    slope = np.where(ok, np.abs(np.diff(r, axis=1)) / np.where(ok, dist, 1.0), 0.0)
    per_seg = slope.max(1)
    return {"max": float(slope.max()), "p95": float(np.percentile(per_seg, 95)),
            "median": float(np.median(per_seg)), "n_segments": int(n_segments),
            "n_points": int(n_points)}


def _run_expert_and_policy(run_dir: Path, reward: LearnedReward, policy_episodes: int,
                           seed: int) -> tuple[np.ndarray, np.ndarray, dict]:
    """The run's expert state-actions (the pairs its reward was trained on) and state-actions
    of its final (stochastic) policy, as features."""
    cfg = stored_config(read_json(run_dir / "config.json", "RUN_DIR", require=("config",))[
        "config"])
    spec = env_spec(cfg.env)
    demo_file = Path(cfg.demo_file) if cfg.demo_file else shipped_demos_path(cfg.env)
    demos = load_demos(demo_file, spec, cfg.demos)
    rows = subsample_demos(demos, cfg.demo_subsample, cfg.seed).rows
    expert = sa_features(demos.observations[rows], demos.actions[rows], spec).numpy()
    policy = load_final_policy(run_dir, spec, "RUN_DIR")
    rollouts = Demonstrations.from_policy(policy, spec, policy_episodes, seed=seed,
                                          deterministic=False)
    pol = sa_features(rollouts.observations, rollouts.actions, spec).numpy()
    info = {"env_id": spec.env_id, "algo": cfg.algo, "demos": cfg.demos,
            "demo_subsample": cfg.demo_subsample, "seed": cfg.seed,
            "expert_pairs": int(expert.shape[0]), "policy_pairs": int(pol.shape[0]),
            "policy_episodes": policy_episodes}
    return expert, pol, info


@dataclass(frozen=True)
class RunSurface:
    """A finished WAIL / GAIL run's reward surface and smoothness numbers
    (:func:`run_reward_surface`; drawn by :func:`draw_reward_surface`).

    Attributes
    ----------
    board : :class:`PCABoard` of the run's expert pairs.
    z : (n, n) the reward on ``board`` rescaled to [0, 1] (:func:`reward_surface`).
    report : the numbers: the run's task, algo, demos, demo_subsample, seed, pair counts, the
        board's raw reward range, ``lipschitz`` (:func:`segment_lipschitz` between expert and
        policy state-actions) and ``lipschitz_scaled`` (the same divided by the board's reward
        range, i.e. on the picture's [0, 1] scale).
    """

    board: PCABoard
    z: np.ndarray
    report: dict


PCA_SPACES = ("raw", "standardised")


def run_reward_surface(run_dir: str | Path, n: int = 80, n_segments: int = 256,
                       policy_episodes: int = 4, seed: int = 0, pca: str = "raw") -> RunSurface:
    r"""The reward surface of a finished run on the :func:`pca_board` of its expert pairs (the
    pairs its reward was trained on) and :func:`segment_lipschitz` of its reward along
    segments from those pairs to state-actions of ``policy_episodes`` episodes of its final
    stochastic policy (rollouts and segments seeded by ``seed``). ``pca``: ``raw`` (the
    paper's) or ``standardised`` (the PCA of the features in the ground cost's units,
    :math:`(x - \mu_E)/\sigma_E`: on Humanoid the raw plane is that of the few contact-force
    coordinates with the largest variance). A reward trained on some observation groups
    (``TrainConfig.cost_obs_groups``) gets the PCA of the coordinates it sees (its scaler's
    ``columns``), and the Lipschitz constant is in its ground cost's units."""
    if pca not in PCA_SPACES:
        raise ValueError(f"pca must be one of {PCA_SPACES}, got {pca!r}")
    d = Path(run_dir)
    reward = LearnedReward.from_run(d, "RUN_DIR")
    expert, pol, info = _run_expert_and_policy(d, reward, policy_episodes, seed)
    scale = None if pca == "raw" else (reward.scaler.mean.numpy(), reward.scaler.std.numpy())
    board = pca_board(expert, n, scale=scale, columns=reward.scaler.columns)
    z, lo, hi = reward_surface(reward, board)
    lip = segment_lipschitz(reward, reward.scaled, expert, pol, n_segments, seed=seed)
    scale = hi - lo if hi > lo else 1.0
    lip_scaled = {k: lip[k] / scale for k in ("max", "p95", "median")}
    report = {"run_dir": str(d), **info, "board_reward_min": lo, "board_reward_max": hi,
              "lipschitz": lip, "lipschitz_scaled": lip_scaled, "grid": n, "pca": pca,
              "pca_explained": [float(x) for x in board.explained]}
    return RunSurface(board, z, report)


def draw_reward_surface(ax, surface: RunSurface, title: str | None = None):
    """Draw ``surface`` on the matplotlib axes ``ax``: the [0, 1] reward image over the PCA
    plane, the projected expert pairs, and (default title) the run's Lipschitz numbers.
    Returns the image (for a colour bar)."""
    b, rep = surface.board, surface.report
    im = ax.imshow(surface.z, origin="lower", cmap="viridis", aspect="auto",
                   extent=[b.g1.min(), b.g1.max(), b.g2.min(), b.g2.max()])
    ax.scatter(b.projected[:, 0], b.projected[:, 1], s=3, c="w", alpha=0.5,
               label="expert state-actions")
    if title is None:
        lip, sc = rep["lipschitz"], rep["lipschitz_scaled"]
        name = "WAIL reward $r_w$" if rep["algo"] == "wail" else r"GAIL reward $-\log D$"
        title = (f"{name}: {rep['env_id']}, N={rep['demos']}\n"
                 f"Lipschitz along expert-policy segments: max {lip['max']:.3g}, "
                 f"median {lip['median']:.3g}\n([0, 1] scale: max {sc['max']:.3g},"
                 f" median {sc['median']:.3g})")
    ax.set_title(title, fontsize=8)
    unit = " (standardised)" if b.standardised else ""
    ex = b.explained if b.explained is not None else [np.nan, np.nan]
    ax.set_xlabel(f"principal component 1{unit}, {100 * ex[0]:.0f}% of variance")
    ax.set_ylabel(f"principal component 2{unit}, {100 * ex[1]:.0f}%")
    ax.legend(fontsize=7, loc="upper right")
    return im


def plot_reward_surfaces(run_dirs: list[str | Path], out: str | Path, n: int = 80,
                         n_segments: int = 256, policy_episodes: int = 4,
                         seed: int = 0, json_out: str | Path | None = None,
                         command: str | None = None, pca: str = "raw") -> tuple[Path, Path]:
    """One reward-surface panel per WAIL / GAIL run (:func:`run_reward_surface`,
    :func:`draw_reward_surface`). Writes the PNG ``out`` and the numbers to ``json_out``
    (default: ``out`` with suffix ``.json``): ``{"command", "settings", "runs": [report,
    ...]}``."""
    import matplotlib  # lazy: matplotlib loads only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after choosing the Agg backend

    # at most four panels a row (two WAIL / GAIL pairs of seeds), so a ten-seed figure stays
    # readable on a page instead of one strip of twenty
    cols = min(len(run_dirs), 4)
    rows = -(-len(run_dirs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.5 * cols, 4.3 * rows), squeeze=False)
    for ax in axes.flat[len(run_dirs):]:
        ax.set_visible(False)
    report = []
    for ax, d in zip(axes.flat, run_dirs, strict=False):
        surf = run_reward_surface(d, n, n_segments, policy_episodes, seed, pca)
        report.append(surf.report)
        plt.colorbar(draw_reward_surface(ax, surf), ax=ax, label="reward, rescaled to [0, 1]")
    png = save_figure(fig, out)
    js = Path(json_out) if json_out is not None else png.with_suffix(".json")
    js.parent.mkdir(parents=True, exist_ok=True)
    doc = {"command": command, "figure": str(png),
           "settings": {"grid": n, "segments": n_segments, "policy_episodes": policy_episodes,
                        "seed": seed, "pca": pca},
           "runs": report}
    js.write_text(json.dumps(doc, indent=2) + "\n")
    return png, js


def reward_surface_main(argv=None) -> None:
    """``python -m continuous.plot reward-surface``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    p = CLIParser(
        prog="python -m continuous.plot reward-surface",
        description="Reward surfaces of WAIL / GAIL runs on the expert's PCA plane (paper "
                    "Fig. 3) with an empirical Lipschitz constant of each reward along random "
                    "expert-to-policy segments (in the standardised [s, a] space of the ground "
                    "cost).")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                   help="finished WAIL / GAIL run directories of continuous.train (each has "
                        "final_model.pt and config.json); one panel each")
    p.add_argument("--out", default=None,
                   help="PNG path (default: RUN_DIR/reward_surface.png of the first run)")
    p.add_argument("--json", default=None, dest="json_out",
                   help="where the numbers go (default: the PNG path with .json)")
    p.add_argument("--grid", type=int, default=80, help="grid points per axis (default 80)")
    p.add_argument("--segments", type=int, default=256,
                   help="random expert-policy segments for the Lipschitz estimate (default 256)")
    p.add_argument("--policy-episodes", type=int, default=4,
                   help="episodes of the run's final stochastic policy giving the policy "
                        "state-actions (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the rollouts and segments (default 0)")
    p.add_argument("--pca", choices=PCA_SPACES, default="raw",
                   help="the plane of the picture: the PCA of the raw [s, a] features (raw, "
                        "the paper's; default) or of the features standardised as in the "
                        "ground cost (standardised)")
    a = p.parse_args(argv)
    out = a.out or Path(a.run_dirs[0]) / "reward_surface.png"
    command = "python -m continuous.plot reward-surface " + " ".join(shlex.quote(x) for x in argv)
    try:
        png, js = plot_reward_surfaces(a.run_dirs, out, a.grid, a.segments, a.policy_episodes,
                                       a.seed, a.json_out, command, a.pca)
    except (FileNotFoundError, ValueError) as e:
        p.exit(2, f"error: {e}\n")
    print(png)
    print(js)


if __name__ == "__main__":
    main()
