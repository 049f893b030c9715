"""Push recovery and slope walking of a B4LC preset: recovery rate per push direction, force and
point of the stride.

    python scripts/push_sweep.py --controller hand_tuned --output docs/evidence/push_sweep_hand_tuned.json
    python scripts/push_sweep.py --forces 300 --phase-bins 8 --slopes --output docs/evidence/push_phase.json

Every (direction, force) runs ``--episodes`` robots per stride phase in one batched env (seeds
seed, seed+1, ...: phase j's robots are seeds seed+j*E..seed+(j+1)*E-1). Each robot is pushed on
the pelvis for ``--duration`` s from a point of its stride: stride phase 0 is heel strike k of its
cyclic walking (k = ``--push-step``, strike 0 starts cyclic walking), 0.5 the next heel strike
(of the other leg), 1 the one after; a phase is interpolated within its step, so the default 0.25
is halfway between strikes k and k+1 (mid-step). ``--phases`` lists the phases, ``--phase-bins
P`` sets the P bin centres (j + 0.5) / P. The strikes are measured in the robot's own unpushed
episode (the same seed walks the same until the push), the push timed by
:class:`b4lc_torch.perturbations.CyclicPush`. Recovered: ``--steps`` walking steps without a fall
(a robot that fell before its push counts as not recovered; the unpushed row shows how many).
Slope rows: the rate of walking ``--steps`` steps on the ``slope`` task at each ``--slopes`` angle.
``--output`` writes the JSON, a CSV of the rows beside it, the CoM-velocity figure (one force,
per direction, all phases) as ``<output stem>.png`` and, with several phases, the recovery
rate over phase and direction per force as ``<output stem>_phase.png``.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

import torch
from tqdm import tqdm

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from b4lc_torch import evaluation as E  # noqa: E402
from b4lc_torch import metrics as M  # noqa: E402
from b4lc_torch.checkpoints import CheckpointError  # noqa: E402
from b4lc_torch.control import load_controller  # noqa: E402
from b4lc_torch.perturbations import DIRECTIONS, TIME_TOL, CyclicPush  # noqa: E402
from b4lc_torch.plots import plot_push_phases, plot_push_response  # noqa: E402

# What the recovery test and the push timing read: stacking only these keeps 30 robots x 40 s small.
KEYS = M.FITNESS_KEYS + (("b4lc", "phase"), ("next", "b4lc", "phase"))
WINDOW = (-0.5, 2.0)  # s around the push start in the figure
LEGS = ("left", "right")


def recovered(td, steps: int) -> torch.Tensor:
    """``[B]`` bool: ``steps`` walking steps (the env's step limit) without a fall."""
    return (M.walking_steps(td) >= steps) & ~M.fell(td)


def stride_time(td, k: int, phase: torch.Tensor) -> tuple[torch.Tensor, list[str | None]]:
    """Per robot the time (s after its cyclic walking starts) at stride phase ``phase[b]`` (in
    [0, 1)) from heel strike k of cyclic walking: phase 2s + f is the fraction f of the way from
    strike k + s to k + s + 1 (NaN if it has too few strikes); and the leg of strike k."""
    cyclic = M.cyclic_walking(td)
    strikes = M.heel_strikes(td) & cyclic[..., None]
    t = td.get("time").reshape(cyclic.shape).double()
    times, legs = torch.full((cyclic.shape[0],), float("nan"), dtype=torch.float64), []
    for b in range(cyclic.shape[0]):
        rows, leg = torch.nonzero(strikes[b], as_tuple=True)
        step, frac = divmod(2 * float(phase[b]), 1.0)
        s = k + int(step)
        if rows.numel() < s + 2:
            legs.append(None)
            continue
        start = t[b, torch.nonzero(cyclic[b])[0, 0]]
        times[b] = t[b, rows[s]] + frac * (t[b, rows[s + 1]] - t[b, rows[s]]) - start
        legs.append(LEGS[int(leg[k])])
    return times, legs


def around(td, start: torch.Tensor) -> dict:
    """CoM velocity of each robot with a finite ``start`` (s, episode time) in :data:`WINDOW`
    around it: ``{"t": [W], "vx", "vy": [E, W]}``, NaN outside the episode."""
    dt = M.control_dt(td)
    lo, hi = round(WINDOW[0] / dt), round(WINDOW[1] / dt)
    valid = M.episode_mask(td)
    t = td.get("time").reshape(valid.shape).double()
    vel = td.get("com_vel")[..., :2].double().masked_fill(~valid[..., None], float("nan"))
    rows = []
    for b in torch.nonzero(start.isfinite()).flatten().tolist():
        r0 = int(torch.searchsorted(t[b].contiguous(), start[b] - TIME_TOL))
        idx = torch.arange(r0 + lo, r0 + hi + 1)
        inside = (idx >= 0) & (idx < t.shape[1])
        v = torch.full((idx.numel(), 2), float("nan"), dtype=torch.float64)
        v[inside] = vel[b, idx[inside]]
        rows.append(v)
    v = torch.stack(rows) if rows else torch.empty(0, hi - lo + 1, 2, dtype=torch.float64)
    return {"t": (torch.arange(lo, hi + 1) * dt).tolist(), "vx": v[..., 0].tolist(), "vy": v[..., 1].tolist()}


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--controller", default="hand_tuned", help="preset name or path to a preset YAML")
    p.add_argument("--cfv", default=None, help="pi | off | <learned CFV .pt> (default: the preset's cfv.kind)")
    p.add_argument("--episodes", type=int, default=30, help="robots per cell (seeds seed..seed+E-1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--forces", type=float, nargs="+", default=[200.0, 300.0, 350.0], help="N")
    p.add_argument("--directions", nargs="+", default=list(DIRECTIONS)[:4], choices=list(DIRECTIONS),
                   help="default: the four main directions")
    p.add_argument("--duration", type=float, default=0.2, help="s of each push")
    p.add_argument("--push-step", type=int, default=8,
                   help="heel strike k of cyclic walking that starts the stride of the pushes")
    p.add_argument("--phases", type=float, nargs="+", default=[0.25],
                   help="stride phases of the pushes (0: strike k, 0.5: the next strike; 0.25: mid-step)")
    p.add_argument("--phase-bins", type=int, default=None,
                   help="push at the centres (j + 0.5) / P of P stride-phase bins (instead of --phases)")
    p.add_argument("--slopes", type=float, nargs="*", default=[5.0, -5.0, 10.0, -10.0], help="deg (> 0 uphill)")
    p.add_argument("--steps", type=int, default=30, help="walking steps that count as recovered")
    p.add_argument("--time-limit", type=float, default=40.0, help="s per episode")
    p.add_argument("--figure-force", type=float, default=300.0,
                   help="force (N) of the CoM-velocity figure (default 300; else the first --forces)")
    p.add_argument("--no-compile", action="store_true", help="run the controller eagerly")
    p.add_argument("--output", default=None, help="JSON path (+ .csv and .png beside it)")
    a = p.parse_args()
    for name in ("episodes", "steps"):
        if getattr(a, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if a.push_step < 0:
        p.error("--push-step must be >= 0")
    if a.phase_bins is not None:
        if a.phase_bins < 1:
            p.error("--phase-bins must be >= 1")
        a.phases = [(j + 0.5) / a.phase_bins for j in range(a.phase_bins)]
    if not all(0.0 <= x < 1.0 for x in a.phases):
        p.error("--phases must lie in [0, 1)")
    if not a.duration > 0 or not a.time_limit > 0:
        p.error("--duration and --time-limit must be > 0")
    return a


def main() -> None:
    a = parse_args()
    robots = a.episodes * len(a.phases)
    run = dict(task="walk", episodes=robots, seed=a.seed, steps=a.steps, time_limit=a.time_limit, keys=KEYS)
    cells = [(d, f) for f in a.forces for d in a.directions]
    figure_force = a.figure_force if a.figure_force in a.forces else a.forces[0]
    phase = torch.tensor(a.phases, dtype=torch.float64).repeat_interleave(a.episodes)  # [robots]
    bar = tqdm(total=1 + len(cells) + len(a.slopes), desc="push_sweep", unit="batch")
    try:
        controller = load_controller(a.controller, cfv=a.cfv, compile=not a.no_compile)
        reference = E.run_episodes(controller, **run)
        bar.update()
        push_time, legs = stride_time(reference, a.push_step, phase)
        rows, curves = [], {}
        start = M.cyclic_walking(reference).double().argmax(1)  # first cyclic row per robot
        t0 = reference.get("time").reshape(start.shape[0], -1).double().gather(1, start[:, None])[:, 0]
        curves["no push"] = around(reference, t0 + push_time)
        base = recovered(reference, a.steps)
        rows.append(row("no push", base))
        for direction, force in cells:
            push = CyclicPush([force * c for c in DIRECTIONS[direction]], push_time, a.duration)
            td = E.run_episodes(controller, on_step=push, **run)
            ok = recovered(td, a.steps)
            for x in a.phases:
                at = phase == x
                rows.append(row("push", ok[at], direction=direction, force=force, phase=x,
                                pushed=int(push.pushed[at].sum())))
            if force == figure_force:
                curves[direction] = around(td, torch.where(push.pushed, push.push_start, float("nan")))
            bar.update()
        for slope in a.slopes:
            slope_run = dict(run, task="slope", episodes=a.episodes)  # no phases: E robots
            ok = recovered(E.run_episodes(controller, **slope_run, slope_deg=slope), a.steps)
            rows.append(row("slope", ok, force=None, slope_deg=slope))
            bar.update()
    except (ValueError, FileNotFoundError, CheckpointError) as e:
        bar.close()
        raise SystemExit("error: " + " ".join(str(e).split())) from None
    bar.close()
    stance = sorted({leg for leg in legs if leg})
    print(format_table(rows, a, stance))
    if a.output:
        write(a, rows, curves, push_time, stance, figure_force)


def row(kind: str, ok: torch.Tensor, direction: str | None = None, force: float | None = 0.0,
        slope_deg: float | None = None, phase: float | None = None, pushed: int = 0) -> dict:
    """A row of the sweep: the recovery rate of the robots ``ok`` [n] (bool)."""
    return {"kind": kind, "direction": direction, "force": force, "phase": phase, "slope_deg": slope_deg,
            "episodes": int(ok.numel()), "pushed": pushed, "recovered": int(ok.sum()),
            "rate": float(ok.float().mean())}


def format_table(rows: list[dict], a: argparse.Namespace, stance: list[str]) -> str:
    """The recovery rates: a force x direction table per stride phase, the unpushed and the slope rows."""
    cell = {(r["direction"], r["force"], r["phase"]): r["rate"] for r in rows if r["kind"] == "push"}
    width = max([10] + [len(d) + 2 for d in a.directions])
    lines = [f"push recovery of {a.controller}: {a.episodes} episodes per cell, {a.duration:g} s pushes "
             f"in the stride from heel strike {a.push_step} of cyclic walking (its leg: "
             f"{', '.join(stance) or '-'}); recovered = {a.steps} steps without a fall"]
    for x in a.phases:
        lines.append(f"stride phase {x:g}")
        lines.append(f"{'force (N)':>10}" + "".join(f"{d:>{width}}" for d in a.directions))
        for f in a.forces:
            lines.append(f"{f:>10g}" + "".join(f"{cell[d, f, x]:>{width}.2f}" for d in a.directions))
    base = next(r for r in rows if r["kind"] == "no push")
    lines.append(f"{'no push':>10}{base['rate']:>10.2f}")
    slopes = [r for r in rows if r["kind"] == "slope"]
    if slopes:
        lines.append(f"{'slope (deg)':>12}" + "".join(f"{r['slope_deg']:>+8g}" for r in slopes))
        lines.append(f"{'walk rate':>12}" + "".join(f"{r['rate']:>8.2f}" for r in slopes))
    return "\n".join(lines)


def write(a, rows, curves, push_time, stance, figure_force) -> None:
    path = Path(a.output)
    path.parent.mkdir(parents=True, exist_ok=True)
    times = push_time[push_time.isfinite()]
    out = {"command": "python scripts/push_sweep.py " + " ".join(sys.argv[1:]), "controller": a.controller,
           "cfv": a.cfv, "episodes": a.episodes, "seed": a.seed, "steps": a.steps, "time_limit": a.time_limit,
           "push": {"duration": a.duration, "push_step": a.push_step, "phases": a.phases, "stance_leg": stance,
                    "time_after_cyclic_start": {"mean": float(times.mean()) if times.numel() else None,
                                                "min": float(times.min()) if times.numel() else None,
                                                "max": float(times.max()) if times.numel() else None}},
           "rows": rows}
    path.write_text(json.dumps(out, indent=2, allow_nan=False) + "\n")
    csv_path = path.with_suffix(".csv")
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    png = plot_push_response(curves, path.with_suffix(".png"), a.duration,
                             title=f"CoM velocity around a {figure_force:g} N, {a.duration:g} s push "
                                   f"({a.controller}, mean ± std)")
    written = [path, csv_path, png]
    if len(a.phases) > 1:
        written.append(plot_push_phases(rows, path.with_name(path.stem + "_phase.png"), a.directions,
                                        title=f"push recovery over the stride ({a.controller}, "
                                              f"{a.duration:g} s pushes, {a.episodes} robots per cell)"))
    print("wrote " + ", ".join(str(p) for p in written))


if __name__ == "__main__":
    main()
