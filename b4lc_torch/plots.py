"""Training figures from the CSV logs of a run folder (shared by the trainers and scripts/plot.py).

* Fig. 6 (:func:`plot_pso`, ``<run_dir>/pso.csv``): fitness of the best particle known so far
  (line), the per-iteration mean fitness (line) and, per iteration, the min..max range of the
  particles' fitness (vertical bars).
* Fig. 7 (:func:`plot_emrl`, ``<run_dir>/emrl_episodes.csv``): the average episode return per
  group of episodes (one update of K episodes by default) with min..max vertical bars, and the
  return of the current mean policy when it was evaluated (``<run_dir>/emrl_eval.csv``).

Figures are drawn with matplotlib's object API on an Agg canvas (no pyplot state, headless).
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

__all__ = ["read_csv", "plot_pso", "plot_emrl", "plot_run", "group_returns"]

PSO_CSV, EMRL_CSV, EMRL_EVAL_CSV = "pso.csv", "emrl_episodes.csv", "emrl_eval.csv"
FIG6, FIG7 = "fig6_pso.png", "fig7_emrl.png"


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a CSV log as float arrays (empty / non-numeric cells -> NaN)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"log not found: {path}")
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        fields = list(reader.fieldnames or [])
        rows = list(reader)

    def num(v):
        try:
            return float(v)
        except (TypeError, ValueError):
            return math.nan

    return {k: np.array([num(r.get(k)) for r in rows], dtype=float) for k in fields}


def _figure(width=7.0, height=4.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=120)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def _save(fig, out: Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    return out


def plot_pso(csv_path: str | Path, out: str | Path) -> Path:
    """Fig. 6 from ``pso.csv``; returns the PNG path."""
    d = read_csv(csv_path)
    fig, ax = _figure()
    if d.get("iteration") is not None and d["iteration"].size:
        it = d["iteration"] + 1
        ok = np.isfinite(d["min"]) & np.isfinite(d["max"])
        ax.vlines(it[ok], d["min"][ok], d["max"][ok], color="0.6", linewidth=1.0,
                  label="min / max of the iteration")
        ax.plot(it, d["mean"], color="tab:blue", linewidth=1.2, label="mean of the iteration")
        ax.plot(it, d["best_so_far"], color="orange", linewidth=2.0, label="best particle so far")
        ax.set_xlim(0.5, max(it.max(), 1) + 0.5)
        ax.legend(loc="lower right", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no iterations logged", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("iteration")
    ax.set_ylabel("fitness F (Eq. 5)")
    ax.set_title("PSO of the motor patterns (Fig. 6)")
    ax.grid(alpha=0.3)
    return _save(fig, out)


def group_returns(d: dict[str, np.ndarray], group: int | None = None) -> dict[str, np.ndarray]:
    """Per group of episodes: ``episodes`` (episodes done at the group's end), ``mean``,
    ``min``, ``max`` of the returns. ``group=None``: one group per update (its K episodes);
    otherwise groups of ``ceil(group / K)`` consecutive updates."""
    upd, ret = d["update"], d["return"]
    if upd.size == 0:
        e = np.empty(0)
        return {"episodes": e, "mean": e, "min": e, "max": e}
    updates = np.unique(upd)
    k = int(round(upd.size / updates.size))
    per = 1 if group is None else max(1, math.ceil(int(group) / max(k, 1)))
    gid = np.searchsorted(updates, upd) // per
    out = {"episodes": [], "mean": [], "min": [], "max": []}
    for g in np.unique(gid):
        r = ret[gid == g]
        out["episodes"].append(float(np.nonzero(gid <= g)[0].size))
        out["mean"].append(float(np.nanmean(r)))
        out["min"].append(float(np.nanmin(r)))
        out["max"].append(float(np.nanmax(r)))
    return {k_: np.array(v) for k_, v in out.items()}


def plot_emrl(csv_path: str | Path, out: str | Path, eval_csv: str | Path | None = None,
              group: int | None = None) -> Path:
    """Fig. 7 from ``emrl_episodes.csv`` (+ ``emrl_eval.csv`` if given and present)."""
    d = read_csv(csv_path)
    g = group_returns(d, group)
    fig, ax = _figure()
    if g["episodes"].size:
        ax.vlines(g["episodes"], g["min"], g["max"], color="0.6", linewidth=1.0, label="min / max")
        ax.plot(g["episodes"], g["mean"], color="tab:blue", linewidth=1.5, marker="." if g["episodes"].size < 40 else None,
                label="average return")
    if eval_csv is not None and Path(eval_csv).is_file():
        e = read_csv(eval_csv)
        if e.get("episodes") is not None and e["episodes"].size:
            ax.plot(e["episodes"], e["return"], color="tab:green", linewidth=1.0, marker="x",
                    markersize=4, label="mean policy (evaluation)")
    if not g["episodes"].size:
        ax.text(0.5, 0.5, "no episodes logged", ha="center", va="center", transform=ax.transAxes)
    else:
        ax.legend(loc="lower right", fontsize=8)
    ax.set_xlabel("episodes")
    ax.set_ylabel("return R (Eq. 11)")
    ax.set_title("EM-RL of the CFV reflexes (Fig. 7)")
    ax.grid(alpha=0.3)
    return _save(fig, out)


def plot_run(run_dir: str | Path, group: int | None = None) -> list[Path]:
    """Redraw the figure(s) of a run folder from its CSV logs; returns the PNG paths."""
    run_dir = Path(run_dir)
    out = []
    if (run_dir / PSO_CSV).is_file():
        out.append(plot_pso(run_dir / PSO_CSV, run_dir / FIG6))
    if (run_dir / EMRL_CSV).is_file():
        out.append(plot_emrl(run_dir / EMRL_CSV, run_dir / FIG7, run_dir / EMRL_EVAL_CSV, group))
    if not out:
        raise FileNotFoundError(f"{run_dir} holds neither {PSO_CSV} nor {EMRL_CSV}")
    return out
