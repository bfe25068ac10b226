"""Pictures of an evaluation (entropy curves, paper Fig. 7/8, and a final team map, Fig. 6) and of
training runs (their periodic evaluations against the baselines)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def entropy_plot(curves: dict[tuple, np.ndarray], path: Path, group: str = "targets", title: str = "Team-map entropy") -> None:
    """One panel per target count (group="targets") or per policy (group="num_auvs", Fig. 7)."""
    if group == "targets":
        panels = sorted({k[1] for k in curves})
        label = lambda k: k[0]  # noqa: E731
        pick = lambda k, v: k[1] == v  # noqa: E731
        name = "{} targets"
    else:
        panels = sorted({k[0] for k in curves})
        label = lambda k: f"{k[2]} AUVs"  # noqa: E731
        pick = lambda k, v: k[0] == v  # noqa: E731
        name = "{}"
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.8), squeeze=False, sharey=True)
    for ax, value in zip(axes[0], panels):
        for key in sorted(k for k in curves if pick(k, value)):
            ax.plot(np.arange(1, len(curves[key]) + 1), curves[key], label=label(key), lw=1.5)
        ax.set_title(name.format(value))
        ax.set_xlabel("decision step")
        ax.set_xscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel("entropy of the team map (nats)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def team_map_plot(maps: dict[str, tuple[np.ndarray, np.ndarray]], path: Path, cell_size: tuple[float, float]) -> None:
    """3-D bars of the final team probability map per policy; true targets in red."""
    fig = plt.figure(figsize=(5 * len(maps), 4.5))
    for k, (name, (P, targets)) in enumerate(maps.items()):
        ax = fig.add_subplot(1, len(maps), k + 1, projection="3d")
        ny, nx = P.shape
        ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
        flat = P.ravel()
        colour = np.where(np.isin(np.arange(flat.size), targets), "tab:red", "tab:blue")
        ax.bar3d(ix.ravel() * cell_size[0], iy.ravel() * cell_size[1], 0, cell_size[0] * 0.8, cell_size[1] * 0.8, flat, color=colour, shade=True)
        ax.set_zlim(0, 1)
        ax.set_title(f"{name}: final team map")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("P(target)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_scalars(folder: str | Path) -> Path:
    """The folder of a run's CSV scalars, given the run's `run.out` (<out>/<algorithm>/scalars), its
    <algorithm> folder, or the scalars folder itself (as docs/results/learning keeps them). Raises
    ValueError naming the folder if it holds no periodic evaluation."""
    folder = Path(folder)
    for candidate in (folder, folder / "scalars", *sorted(folder.glob("*/scalars"))):
        if (candidate / "eval" / "learned" / "search_time.csv").exists():
            return candidate
    raise ValueError(f"{folder}: no periodic evaluation logged there (expected eval/learned/search_time.csv under it, its scalars/ or */scalars/: a CSV-logged acsla train run)")


def training_curves(runs: dict[str, Path], path: Path) -> None:
    """From TorchRL CSV logs (<run>/<algorithm>/scalars/*.csv): the periodic evaluation's search
    time against the baselines', the team-map entropy of the training scenarios, and the learner's
    uncertainty reward."""

    def series(scalars: Path, name: str) -> np.ndarray:
        f = scalars / f"{name}.csv"
        return np.loadtxt(f, delimiter=",", ndmin=2) if f.exists() else np.zeros((0, 2))

    fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
    baselines_drawn: set[str] = set()
    for label, scalars in runs.items():
        s = series(scalars, "eval/learned/search_time")
        axes[0].plot(s[:, 0], s[:, 1], "o-", label=label)
        for baseline in sorted(p.name for p in (scalars / "eval").iterdir() if p.is_dir() and p.name != "learned") if (scalars / "eval").exists() else []:
            if baseline not in baselines_drawn:
                b = series(scalars, f"eval/{baseline}/search_time")  # the same seeds every time: one level
                level = b[:, 1].mean()
                side = len(baselines_drawn) % 2  # alternate sides: close levels stay readable
                axes[0].axhline(level, ls="--", color="grey", lw=1)
                axes[0].annotate(f"{baseline} {level:.0f}", (side, level), xycoords=("axes fraction", "data"), xytext=(-2 if side else 2, 2), textcoords="offset points",
                                 fontsize=8, color="grey", ha="right" if side else "left")
                baselines_drawn.add(baseline)
        for ax, name in ((axes[1], "team_entropy"), (axes[2], "reward/uncertainty")):
            v = series(scalars, name)
            ax.plot(v[:, 0], v[:, 1], lw=1, label=label)
    for ax, title in zip(axes, ("evaluation: mean search time (steps)", "team-map entropy while training (nats)", "learner's r_s per step")):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("env step")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
