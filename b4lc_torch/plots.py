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

__all__ = ["read_csv", "plot_pso", "plot_emrl", "plot_run", "group_returns", "episodes_to_fraction",
           "mean_policy_summary"]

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


def group_returns(d: dict[str, np.ndarray], group: int | None = None,
                  column: str | None = None) -> dict[str, np.ndarray]:
    """Per group of episodes: ``episodes`` (episodes done at the group's end), ``mean``,
    ``min``, ``max`` of the returns (``raw_return``, Eq. (11), where the log has it), or of
    another ``column`` of the log (e.g. ``walking_steps``).
    ``group=None``: one group per update (its K episodes); otherwise groups of
    ``ceil(group / K)`` consecutive updates."""
    upd, ret = d["update"], d["return" if column is None else column]
    raw = d.get("raw_return")
    if column is None and raw is not None and raw.size and np.isfinite(raw).all():
        ret = raw  # Eq. (11) itself; "return" may be relative to a common-terrain reference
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


def episodes_to_fraction(e: dict[str, np.ndarray], fraction: float = 0.9) -> float:
    """Episodes done when the mean-policy evaluation (``emrl_eval.csv`` columns ``episodes``,
    ``return``) first reaches ``fraction`` of its final value (the paper: about 45 episodes to
    90 %, Fig. 7); NaN without evaluations."""
    episodes, returns = e.get("episodes"), e.get("return")
    if episodes is None or not episodes.size:
        return math.nan
    return float(episodes[np.argmax(returns >= fraction * returns[-1])])


def mean_policy_summary(e: dict[str, np.ndarray]) -> str:
    """One line on a mean-policy evaluation log: first and final return and
    :func:`episodes_to_fraction` (what ``train.py`` logs and ``scripts/plot.py`` prints)."""
    episodes, returns = e.get("episodes"), e.get("return")
    if episodes is None or not episodes.size:
        return "no mean-policy evaluation"
    return (f"mean-policy return {returns[0]:.4g} after {episodes[0]:.0f} episodes, {returns[-1]:.4g} after "
            f"{episodes[-1]:.0f}; 90 % of the final value first after {episodes_to_fraction(e):.0f} episodes")


#: y-axis name of the return, by ``trainer.return_per`` (b4lc_torch.trainers.emrl.RETURN_PER)
RETURN_LABELS = {"time": "R (Eq. 11)", "step": "R per step (Eq. 11)"}


def plot_emrl(csv_path: str | Path, out: str | Path, eval_csv: str | Path | None = None,
              group: int | None = None, title: str = "EM-RL of the CFV reflexes (Fig. 7)",
              return_per: str = "time") -> Path:
    """Fig. 7 from ``emrl_episodes.csv`` (+ ``emrl_eval.csv`` if given and present); also the
    learning curve of ``trainer=ppo`` (``ppo_episodes.csv``, ``ppo_eval.csv``, same columns).
    ``return_per`` names the return on the axes (``trainer.return_per``). Where the log has
    ``walking_steps``, a lower panel shows them (:func:`_plot_walking_steps`)."""
    label = RETURN_LABELS[return_per]
    d = read_csv(csv_path)
    g = group_returns(d, group)
    e = read_csv(eval_csv) if eval_csv is not None and Path(eval_csv).is_file() else {}
    if d.get("walking_steps") is not None and g["episodes"].size:
        fig, (ax, steps_ax) = _figure_rows(2, height=6.0)
        _plot_walking_steps(steps_ax, group_returns(d, group, "walking_steps"), e)
    else:
        fig, ax = _figure()
        steps_ax = ax
    if g["episodes"].size:
        ax.vlines(g["episodes"], g["min"], g["max"], color="0.6", linewidth=1.0, label="min / max")
        _plot_explored(ax, g, "average return")
    eval_ax, shared = ax, False
    if e.get("episodes") is not None and e["episodes"].size:
        # The same axis where the explored returns are Eq. (11)'s too (raw_return logged);
        # else its own: PPO's episode rewards, or relative returns (about 1) of older runs.
        raw = d.get("raw_return")
        if raw is None or not raw.size or not np.isfinite(raw).all():
            eval_ax = ax.twinx()
            eval_ax.set_ylabel(f"mean-policy return {label}", color="tab:green")
        _plot_mean_policy(eval_ax, e, "return")
        shared = eval_ax is ax
        reached = episodes_to_fraction(e)
        eval_ax.axvline(reached, color="tab:green", linestyle=":", linewidth=1.0,
                        label=f"90 % of the final mean-policy return: {reached:.0f} episodes")
    if not g["episodes"].size:
        ax.text(0.5, 0.5, "no episodes logged", ha="center", va="center", transform=ax.transAxes)
    else:
        lines = ax.get_legend_handles_labels()
        if eval_ax is not ax:
            extra = eval_ax.get_legend_handles_labels()
            lines = (lines[0] + extra[0], lines[1] + extra[1])
        ax.legend(*lines, loc="lower right", fontsize=8)
    steps_ax.set_xlabel("episodes")
    ax.set_ylabel(f"return {label}" if shared else f"explored return {label}")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return _save(fig, out)


def _plot_walking_steps(ax, g: dict[str, np.ndarray], e: dict[str, np.ndarray]) -> None:
    """Fig. 7's lower panel: walking steps per episode (a fall ends an episode early), explored
    (per group, ``g`` of :func:`group_returns`) and of the mean policy (``e``, its evaluations),
    which Eq. (14)'s return mixes with ΔXcom."""
    _plot_explored(ax, g, "explored, average")
    if e.get("walking_steps") is not None and e["walking_steps"].size:
        _plot_mean_policy(ax, e, "walking_steps")
    ax.set_ylabel("walking steps per episode")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)


def _plot_explored(ax, g: dict[str, np.ndarray], label: str) -> None:
    """Fig. 7's per-group mean of the explored episodes (``g`` of :func:`group_returns`)."""
    ax.plot(g["episodes"], g["mean"], color="tab:blue", linewidth=1.5, marker="." if g["episodes"].size < 40 else None,
            label=label)


def _plot_mean_policy(ax, e: dict[str, np.ndarray], column: str) -> None:
    """Fig. 7's mean-policy evaluations (``e``, the eval log): ``column`` over the episodes."""
    ax.plot(e["episodes"], e[column], color="tab:green", linewidth=1.0, marker="x", markersize=4,
            label="mean policy (evaluation)")


def plot_run(run_dir: str | Path, group: int | None = None) -> list[Path]:
    """Redraw the figure(s) of a run folder from its CSV logs; returns the PNG paths."""
    run_dir = Path(run_dir)
    out = []
    if (run_dir / PSO_CSV).is_file():
        out.append(plot_pso(run_dir / PSO_CSV, run_dir / FIG6))
    if (run_dir / EMRL_CSV).is_file():
        return_per = _run_trainer(run_dir).get("return_per") or "time"
        out.append(plot_emrl(run_dir / EMRL_CSV, run_dir / FIG7, run_dir / EMRL_EVAL_CSV, group, return_per=return_per))
    if not out:
        raise FileNotFoundError(f"{run_dir} holds neither {PSO_CSV} nor {EMRL_CSV}")
    return out


# -- Figs. 8-10: from rollout tensordicts (b4lc_torch.evaluation.run_episodes) -------------------

FIG8, FIG9, FIG10 = "fig8_gait_cycle.png", "fig9_pelvis_height.png", "fig10_xcom_correction.png"
__all__ += ["plot_gait_cycle_torques", "plot_pelvis_height", "plot_xcom_correction", "FIG8", "FIG9", "FIG10"]
_RUN_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple")


def _figure_rows(rows: int, width=7.0, height=5.5, sharex=True):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=120)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=sharex)
    return fig, list(np.atleast_1d(axes))


def _note(ax, text):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")


def _robot_rows(td, robot: int):
    """Valid rows of one robot: (time [n] in s, mask [T] bool)."""
    from b4lc_torch import metrics as M

    mask = M.episode_mask(td)[robot]
    if ("next", "time") in td.keys(True):
        t = td.get(("next", "time"))[robot].reshape(mask.shape[0], -1)[:, 0]
    else:
        import torch

        t = (torch.arange(mask.shape[0], dtype=torch.float64) + 1) * M.control_dt(td)
    return np.asarray(t[mask], dtype=float), mask


def _shade_runs(ax, x, on, colour, label=None, alpha=0.18):
    """Shade the x-intervals where the bool array ``on`` holds (one legend label)."""
    on = np.asarray(on, dtype=bool)
    if not on.any():
        return
    edges = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1
    step = float(np.median(np.diff(x))) if x.size > 1 else 1.0
    for i, (s, e) in enumerate(zip(starts, ends)):
        ax.axvspan(x[s] - step / 2, x[e] + step / 2, color=colour, alpha=alpha, linewidth=0,
                   label=label if i == 0 else None)


def plot_gait_cycle_torques(runs: dict, out: str | Path, n_points: int = 100) -> Path:
    """Fig. 8: sagittal ankle (top) and hip (bottom) torque over one normalised gait cycle
    (0-100 %, heel strike to heel strike, both legs' cycles pooled, each cycle using its own leg's
    joint), per run the mean (solid) and min / max (dashed) over all complete cycles of all robots.
    Shaded: the phases where Leg Propel (ankle panel) / Active Hip Swing (hip panel) are active on
    average (mean activity > 0.5) for the first run. Runs without a complete cycle get a note."""
    from b4lc_torch import metrics as M

    fig, (ax_a, ax_h) = _figure_rows(2)
    panels = ((ax_a, M.ANKLE_COLUMNS, ("b4lc", "activity", "leg_propel"), "Leg Propel", "ankle"),
              (ax_h, M.HIP_COLUMNS, ("b4lc", "activity", "active_hip_swing"), "Active Hip Swing", "hip"))
    missing = []
    for ax, cols, act_key, act_name, joint in panels:
        shaded = False
        for i, (name, td) in enumerate(runs.items()):
            colour = _RUN_COLOURS[i % len(_RUN_COLOURS)]
            cyc = M.normalised_cycle(td, lambda d, c=cols: M.joint_torques(d, c), n_points)
            if not any(c.shape[0] for c in cyc["cycles"]):
                if ax is ax_a:
                    missing.append(name)
                continue
            n = sum(c.shape[0] for c in cyc["cycles"])
            phase, pooled = cyc["phase"].numpy(), {k: v.numpy() for k, v in cyc["pooled"].items()}
            if not shaded and act_key in td.keys(True):
                act = M.normalised_cycle(td, act_key, n_points)["pooled"]["mean"].numpy()
                _shade_runs(ax, phase, act > 0.5, colour, f"{act_name} active ({name})")
                shaded = True
            ax.plot(phase, pooled["mean"], color=colour, linewidth=1.8, label=f"{name} mean ({n} cycles)")
            ax.plot(phase, pooled["min"], color=colour, linewidth=0.9, linestyle="--")
            ax.plot(phase, pooled["max"], color=colour, linewidth=0.9, linestyle="--",
                    label=f"{name} min / max")
        ax.set_ylabel(f"{joint} torque (N m)")
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="0.5", linewidth=0.6)
        if ax.lines[1:]:
            ax.legend(loc="best", fontsize=7)
    if missing:
        _note(ax_a, "no complete gait cycle: " + ", ".join(missing))
    ax_a.set_xlim(0, 100)
    ax_a.set_title("Sagittal torques over one gait cycle (Fig. 8)")
    ax_h.set_xlabel("gait cycle (%)")
    return _save(fig, out)


def _stance(td, robot, mask):
    """[n, 2] bool: leg in a stance phase (weight acceptance, propulsion, stabilisation)."""
    from b4lc_torch.control import phases as P

    ph = td.get(("next", "b4lc", "phase"))[robot][mask]
    stance = (ph == P.WEIGHT_ACCEPTANCE) | (ph == P.PROPULSION) | (ph == P.STABILIZATION)
    return np.asarray(stance, dtype=bool).reshape(-1, 2)


def plot_pelvis_height(td, out: str | Path, robot: int = 0) -> Path:
    """Fig. 9: pelvis height (``"pelvis_pos"`` z) over time for one robot, left / right stance
    phases shaded blue / red (both shaded: double support)."""
    t, mask = _robot_rows(td, robot)
    fig, ax = _figure(7.0, 3.5)
    if t.size:
        z = np.asarray(td.get("pelvis_pos")[robot][mask][:, 2], dtype=float)
        stance = _stance(td, robot, mask)
        _shade_runs(ax, t, stance[:, 0], "tab:blue", "left stance")
        _shade_runs(ax, t, stance[:, 1], "tab:red", "right stance")
        ax.plot(t, z, color="k", linewidth=1.2, label="pelvis height")
        ax.set_xlim(t[0], t[-1])
        ax.legend(loc="lower right", fontsize=8)
    else:
        _note(ax, "no valid rows")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("pelvis height (m)")
    ax.set_title(f"Pelvis height, robot {robot} (Fig. 9)")
    ax.grid(alpha=0.3)
    return _save(fig, out)


def plot_xcom_correction(td, out: str | Path, robot: int = 0) -> Path:
    """Fig. 10: ΔXcom of the Xcom Correction reflex (top) and the left / right sagittal ankle
    torques (bottom) over time for one robot."""
    from b4lc_torch import metrics as M

    t, mask = _robot_rows(td, robot)
    fig, (ax_x, ax_t) = _figure_rows(2)
    if t.size:
        dx = np.asarray(M.delta_xcom(td)[robot][mask], dtype=float)
        tau = np.asarray(M.joint_torques(td, M.ANKLE_COLUMNS)[robot][mask], dtype=float)
        ax_x.plot(t, dx, color="tab:purple", linewidth=1.0)
        ax_t.plot(t, tau[:, 0], color="tab:blue", linewidth=1.0, label="left ankle")
        ax_t.plot(t, tau[:, 1], color="tab:red", linewidth=1.0, label="right ankle")
        ax_t.legend(loc="best", fontsize=8)
        ax_x.set_xlim(t[0], t[-1])
    else:
        _note(ax_x, "no valid rows")
    for ax in (ax_x, ax_t):
        ax.axhline(0.0, color="0.5", linewidth=0.6)
        ax.grid(alpha=0.3)
    ax_x.set_ylabel("ΔXcom (m)")
    ax_t.set_ylabel("ankle torque (N m)")
    ax_t.set_xlabel("time (s)")
    ax_x.set_title(f"Xcom Correction, robot {robot} (Fig. 10)")
    return _save(fig, out)


FIG_PUSH = "push_com_vel.png"
__all__ += ["plot_push_response", "FIG_PUSH"]


def plot_push_response(curves: dict, out: str | Path, duration: float | None = None,
                       title: str = "CoM velocity around the push") -> Path:
    """Forward (top) and lateral (bottom) CoM velocity around a push: per curve (``{label: {"t":
    [W] s from the push start, "vx", "vy": [E, W] m/s}}``, NaN after an episode ended; the first
    is drawn grey, as the unpushed reference) the mean over its episodes (line) and ± one
    standard deviation (band); the push, ``duration`` s from 0, is shaded."""
    fig, axes = _figure_rows(2, 7.0, 5.5)
    colours = ("0.45",) + _RUN_COLOURS
    for (label, c), colour in zip(curves.items(), colours):
        t = np.asarray(c["t"], dtype=float)
        for ax, key in zip(axes, ("vx", "vy")):
            v = np.asarray(c[key], dtype=float).reshape(-1, t.size)
            alive = np.isfinite(v).any(0)  # where no episode is left, nanmean would warn
            if not alive.any():
                continue
            mean = np.full(t.size, np.nan)
            std = np.full(t.size, np.nan)
            mean[alive], std[alive] = np.nanmean(v[:, alive], 0), np.nanstd(v[:, alive], 0)
            ax.fill_between(t, mean - std, mean + std, color=colour, alpha=0.2, linewidth=0)
            ax.plot(t, mean, color=colour, linewidth=1.2, label=f"{label} (n={v.shape[0]})")
    for ax, name in zip(axes, ("forward (x)", "lateral (y, + left)")):
        if duration:
            ax.axvspan(0.0, duration, color="k", alpha=0.08, linewidth=0)
        ax.set_ylabel(f"{name} CoM velocity (m/s)")
        ax.grid(alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(loc="best", fontsize=8)
    else:
        _note(axes[0], "no pushed episodes")
    axes[0].set_title(title)
    axes[-1].set_xlabel("time from the push start (s)")
    return _save(fig, out)


__all__ += ["plot_push_phases"]


def plot_push_phases(rows: list[dict], out: str | Path, directions: list[str],
                     title: str = "push recovery over the stride") -> Path:
    """Recovery rate over stride phase (columns) and push direction (rows), one heat map per
    force, from the ``kind == "push"`` rows of ``scripts/push_sweep.py`` (each with
    ``direction``, ``force``, ``phase``, ``rate``); each cell is coloured (red 0 to green 1) and
    labelled with its rate."""
    push = [r for r in rows if r["kind"] == "push"]
    forces = sorted({r["force"] for r in push})
    phases = sorted({r["phase"] for r in push})
    fig, axes = _figure_rows(len(forces), 1.2 + 0.75 * len(phases), 0.9 + 0.42 * len(directions) * len(forces),
                             sharex=False)
    rate = {(r["direction"], r["force"], r["phase"]): r["rate"] for r in push}
    for ax, force in zip(axes, forces):
        grid = np.array([[rate.get((d, force, x), np.nan) for x in phases] for d in directions])
        ax.imshow(grid, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto")  # red 0 to green 1
        for (i, j), v in np.ndenumerate(grid):
            ax.text(j, i, "-" if np.isnan(v) else f"{v:.2f}", ha="center", va="center", fontsize=7)
        ax.set_yticks(range(len(directions)), directions, fontsize=8)
        ax.set_xticks(range(len(phases)), [f"{x:.3g}" for x in phases], fontsize=8)
        ax.set_ylabel(f"{force:g} N")
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("stride phase of the push (0: heel strike k, 0.5: the next one)")
    return _save(fig, out)


__all__ += ["plot_learning_curves"]


def plot_learning_curves(runs: dict[str, str | Path], out: str | Path, group: int | None = None) -> Path:
    """Learning curves of several CFV training runs in one figure (e.g. ``trainer=emrl`` beside
    ``trainer=ppo``): per run folder (``{label: run_dir}``) the explored return of Eq. (11) per
    group of episodes (its ``*_episodes.csv``) above, the fraction of those episodes that fell
    (per ``group`` episodes, 10 if None) in the middle, the mean-policy evaluation return (its
    ``*_eval.csv``, the same evaluation problem for every trainer) below, against episodes."""
    fig, (top, middle, bottom) = _figure_rows(3, height=7.5, sharex=True)
    for (label, run_dir), colour in zip(runs.items(), _RUN_COLOURS):
        run_dir = Path(run_dir)
        episodes = sorted(run_dir.glob("*_episodes.csv"))
        if not episodes:
            raise FileNotFoundError(f"{run_dir} holds no *_episodes.csv (a trainer=emrl or trainer=ppo run folder)")
        # An EM-RL exploration runs ``trainer.terrains`` episodes (its run config says how many):
        # the x axis counts simulated episodes for every trainer.
        per_row = _episodes_per_row(run_dir)
        log = read_csv(episodes[0])
        g = group_returns(log, group)
        g["episodes"] = g["episodes"] * per_row
        top.plot(g["episodes"], g["mean"], color=colour, linewidth=1.5, label=label)
        top.fill_between(g["episodes"], g["min"], g["max"], color=colour, alpha=0.15)
        if log.get("fell") is not None:
            f = group_returns(log, group or 10, column="fell")
            middle.plot(f["episodes"] * per_row, f["mean"], color=colour, linewidth=1.2, label=label)
        evals = sorted(run_dir.glob("*_eval.csv"))
        e = read_csv(evals[0]) if evals else {}
        if e.get("episodes") is not None and e["episodes"].size:
            bottom.plot(e["episodes"] * per_row, e["return"], color=colour, marker="x", markersize=4, linewidth=1.0,
                        label=label)
    top.set_ylabel("explored return (Eq. 11)")
    top.legend(loc="lower right", fontsize=8)
    middle.set_ylabel(f"fell (per {group or 10} episodes)")
    middle.set_ylim(-0.02, 1.02)
    bottom.set_ylabel("mean-policy return")
    bottom.set_xlabel("simulated episodes")
    top.set_title("CFV reflex learning: explored returns and falls, mean-policy returns")
    return _save(fig, Path(out))


def _run_trainer(run_dir: Path) -> dict:
    """The ``trainer`` settings of a run folder (its ``.hydra/config.yaml``); {} without one."""
    import yaml

    config = Path(run_dir) / ".hydra" / "config.yaml"
    if not config.is_file():
        return {}
    return (yaml.safe_load(config.read_text()) or {}).get("trainer") or {}


def _episodes_per_row(run_dir: Path) -> int:
    """Episodes simulated per row of a run's episode log: ``trainer.terrains`` of an EM-RL run,
    else 1."""
    trainer = _run_trainer(run_dir)
    return int(trainer.get("terrains") or 1) if trainer.get("name") == "emrl" else 1
