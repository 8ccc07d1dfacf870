"""The plots that fit a study: line plots for one varied parameter, heat maps and a stability map for
two, figure-against-parameter scatters for more; for tuning Optuna's own matplotlib views (history,
parallel coordinates, the Pareto front) and each objective against each tuned parameter."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from .figures import UNITS
from .spaces import Fixed
from .spec import Study, pareto_front

STATUS_COLOURS = {"complete": "tab:green", "fallen": "tab:red", "failed": "tab:grey"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _label(name: str) -> str:
    unit = UNITS.get(name)
    return f"{name} ({unit})" if unit else name


def _number(value) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan


def sweep_plots(study: Study, rows: list[dict], folder: Path) -> list[Path]:
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    varied = [n for n, s in study.spaces.items() if not isinstance(s, Fixed) and len(s.points()) > 1]
    made = []
    if len(varied) == 2:
        made.append(stability_map(study, rows, varied, folder / "stability_map.png"))
        for figure in study.plots:
            made.append(heat_map(rows, varied, figure, folder / f"{figure}_map.png", study.name))
        return made
    for figure in study.plots:
        fig, axes = plt.subplots(1, len(varied), figsize=(6 * len(varied), 4), squeeze=False)
        for ax, name in zip(axes[0], varied):
            numeric = all(isinstance(r.get(name), (int, float)) for r in rows)
            ordered = sorted(rows, key=lambda r: r.get(name) if numeric else str(r.get(name)))
            x = [r.get(name) if numeric else str(r.get(name)) for r in ordered]
            y = [_number(r.get(figure)) for r in ordered]
            if len(varied) == 1:
                ax.plot(x, y, color="tab:blue", linewidth=1.2, zorder=1)
            for status, colour in STATUS_COLOURS.items():
                picked = [(xi, yi) for xi, yi, r in zip(x, y, ordered) if r["status"] == status]
                if picked:
                    ax.scatter(*zip(*picked), color=colour, marker="x" if status != "complete" else "o",
                               s=22, label=status, zorder=2)
            ax.set_xlabel(name)
            ax.set_ylabel(_label(figure))
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"{study.name}: {figure}")
        fig.tight_layout()
        path = folder / f"{figure}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        made.append(path)
    return made


def _grid(rows: list[dict], varied: list[str]):
    xs = sorted({r[varied[0]] for r in rows})
    ys = sorted({r[varied[1]] for r in rows})
    return xs, ys


def heat_map(rows: list[dict], varied: list[str], figure: str, path: Path, title: str) -> Path:
    plt = _pyplot()
    xs, ys = _grid(rows, varied)
    values = np.full((len(ys), len(xs)), np.nan)
    for r in rows:
        values[ys.index(r[varied[1]]), xs.index(r[varied[0]])] = _number(r.get(figure))
    fig, ax = plt.subplots(figsize=(7, 5))
    mesh = ax.imshow(values, origin="lower", aspect="auto", cmap="viridis",
                     extent=(-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5))
    _ticks(ax, xs, ys, varied)
    fig.colorbar(mesh, ax=ax, label=_label(figure))
    for r in rows:
        if r["status"] == "fallen":
            ax.text(xs.index(r[varied[0]]), ys.index(r[varied[1]]), "x", ha="center", va="center", color="red")
    ax.set_title(f"{title}: {figure} (x: fallen)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def stability_map(study: Study, rows: list[dict], varied: list[str], path: Path) -> Path:
    """Fallen (red), standing (green) or failed (grey) over the grid of the two varied parameters."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    xs, ys = _grid(rows, varied)
    code = {"complete": 0, "fallen": 1, "failed": 2}
    values = np.full((len(ys), len(xs)), np.nan)
    for r in rows:
        values[ys.index(r[varied[1]]), xs.index(r[varied[0]])] = code[r["status"]]
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.imshow(values, origin="lower", aspect="auto", vmin=0, vmax=2,
              cmap=ListedColormap(["#7fc97f", "#e31a1c", "#bdbdbd"]),
              extent=(-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5))
    _ticks(ax, xs, ys, varied)
    ax.legend(handles=[Patch(color="#7fc97f", label="stands"), Patch(color="#e31a1c", label="fallen"),
                       Patch(color="#bdbdbd", label="failed")], fontsize=8, loc="upper left", bbox_to_anchor=(1, 1))
    ax.set_title(f"{study.name}: stability map")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _ticks(ax, xs, ys, varied) -> None:
    ax.set_xticks(range(len(xs)), [f"{x:.3g}" if isinstance(x, float) else str(x) for x in xs], rotation=45)
    ax.set_yticks(range(len(ys)), [f"{y:.3g}" if isinstance(y, float) else str(y) for y in ys])
    ax.set_xlabel(varied[0])
    ax.set_ylabel(varied[1])


def tuning_plots(study: Study, rows: list[dict], optuna_study, folder: Path) -> list[Path]:
    """Optuna's optimisation history (one objective) or Pareto front (several), its parallel
    coordinates, and each objective against each tuned parameter (coloured by status)."""
    import optuna
    from optuna.visualization import matplotlib as views

    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    made = []
    names = [f for f, _ in study.goal.objectives]
    completed = [t for t in optuna_study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    if not completed:
        return made
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # the views are "experimental"
        if len(names) == 1:
            made.append(_save(views.plot_optimization_history(optuna_study, target_name=names[0]),
                              folder / "optimization_history.png", plt))
            made.append(_save(views.plot_parallel_coordinate(optuna_study, target_name=names[0]),
                              folder / "parallel_coordinate.png", plt))
        else:
            made.append(_save(views.plot_pareto_front(optuna_study, target_names=names),
                              folder / "pareto_front.png", plt))
            for i, name in enumerate(names):
                made.append(_save(views.plot_parallel_coordinate(optuna_study, target=lambda t, i=i: t.values[i],
                                                                 target_name=name),
                                  folder / f"parallel_coordinate_{name}.png", plt))
    made.append(objective_scatter(study, rows, folder / "objectives_by_parameter.png"))
    return made


def _save(axes, path: Path, plt) -> Path:
    figure = np.ravel(axes)[0].figure if isinstance(axes, np.ndarray) else axes.figure
    figure.set_size_inches(9, 5.5)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def objective_scatter(study: Study, rows: list[dict], path: Path) -> Path:
    plt = _pyplot()
    tuned = [n for n, s in study.spaces.items() if not isinstance(s, Fixed)]
    names = [f for f, _ in study.goal.objectives]
    front = {r["number"] for r in pareto_front(rows, study.goal)}
    fig, axes = plt.subplots(len(names), len(tuned), figsize=(3.2 * len(tuned), 2.8 * len(names)), squeeze=False)
    for i, figure in enumerate(names):
        for j, name in enumerate(tuned):
            ax = axes[i][j]
            for status, colour in STATUS_COLOURS.items():
                picked = [(r[name], _number(r.get(figure))) for r in rows if r["status"] == status
                          and isinstance(r.get(name), (int, float))]
                if picked:
                    ax.scatter(*zip(*picked), s=8, color=colour, alpha=0.6, label=status)
            best = [(r[name], _number(r.get(figure))) for r in rows if r["number"] in front]
            if best:
                ax.scatter(*zip(*best), s=28, facecolors="none", edgecolors="black", label="best (feasible)")
            if study.spaces[name].__class__.__name__ == "Range" and getattr(study.spaces[name], "log", False):
                ax.set_xscale("log")
            ax.set_xlabel(name, fontsize=8)
            if j == 0:
                ax.set_ylabel(_label(figure), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{study.name}: objectives against the tuned parameters")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
