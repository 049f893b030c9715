"""Push recovery and slope walking of a B4LC preset: recovery rate per push direction and force.

    python scripts/push_sweep.py --controller hand_tuned --output docs/evidence/push_sweep_hand_tuned.json

Every cell (direction x force) runs ``--episodes`` robots (seeds seed..seed+E-1) in one batched
env. Each robot is pushed on the pelvis for ``--duration`` s mid-step: from halfway between heel
strikes k and k+1 of its cyclic walking (k = ``--push-step``, strike 0 starts cyclic walking), as
measured in its own unpushed episode (the same seed walks the same until the push), timed by
:class:`b4lc_torch.perturbations.CyclicPush`. Recovered: ``--steps`` walking steps without a fall
(a robot that fell before its push counts as not recovered; the unpushed row shows how many).
Slope rows: the rate of walking ``--steps`` steps on the ``slope`` task at each ``--slopes`` angle.
``--output`` writes the JSON, a CSV of the rows beside it and the CoM-velocity figure (one force,
per direction) as ``<output stem>.png``.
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
from b4lc_torch.plots import plot_push_response  # noqa: E402

# What the recovery test and the push timing read: stacking only these keeps 30 robots x 40 s small.
KEYS = M.FITNESS_KEYS + (("b4lc", "phase"), ("next", "b4lc", "phase"))
WINDOW = (-0.5, 2.0)  # s around the push start in the figure
LEGS = ("left", "right")


def recovered(td, steps: int) -> torch.Tensor:
    """``[B]`` bool: ``steps`` walking steps (the env's step limit) without a fall."""
    return (M.walking_steps(td) >= steps) & ~M.fell(td)


def mid_step(td, k: int) -> tuple[torch.Tensor, list[str | None]]:
    """Per robot the time (s after its cyclic walking starts) halfway between heel strikes k and
    k + 1 of cyclic walking (NaN if it has fewer), and the stance leg then (the leg of strike k)."""
    cyclic = M.cyclic_walking(td)
    strikes = M.heel_strikes(td) & cyclic[..., None]
    t = td.get("time").reshape(cyclic.shape).double()
    times, legs = torch.full((cyclic.shape[0],), float("nan"), dtype=torch.float64), []
    for b in range(cyclic.shape[0]):
        rows, leg = torch.nonzero(strikes[b], as_tuple=True)
        if rows.numel() < k + 2:
            legs.append(None)
            continue
        start = t[b, torch.nonzero(cyclic[b])[0, 0]]
        times[b] = 0.5 * (t[b, rows[k]] + t[b, rows[k + 1]]) - start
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
    p.add_argument("--directions", nargs="+", default=list(DIRECTIONS), choices=list(DIRECTIONS))
    p.add_argument("--duration", type=float, default=0.2, help="s of each push")
    p.add_argument("--push-step", type=int, default=8,
                   help="push halfway between heel strikes k and k+1 of cyclic walking")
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
    if not a.duration > 0 or not a.time_limit > 0:
        p.error("--duration and --time-limit must be > 0")
    return a


def main() -> None:
    a = parse_args()
    run = dict(task="walk", episodes=a.episodes, seed=a.seed, steps=a.steps, time_limit=a.time_limit, keys=KEYS)
    cells = [(d, f) for f in a.forces for d in a.directions]
    figure_force = a.figure_force if a.figure_force in a.forces else a.forces[0]
    bar = tqdm(total=1 + len(cells) + len(a.slopes), desc="push_sweep", unit="batch")
    try:
        controller = load_controller(a.controller, cfv=a.cfv, compile=not a.no_compile)
        reference = E.run_episodes(controller, **run)
        bar.update()
        push_time, legs = mid_step(reference, a.push_step)
        rows, curves = [], {}
        start = M.cyclic_walking(reference).double().argmax(1)  # first cyclic row per robot
        t0 = reference.get("time").reshape(start.shape[0], -1).double().gather(1, start[:, None])[:, 0]
        curves["no push"] = around(reference, t0 + push_time)
        base = recovered(reference, a.steps)
        rows.append({"kind": "no push", "direction": None, "force": 0.0, "slope_deg": None,
                     "episodes": a.episodes, "pushed": 0, "recovered": int(base.sum()),
                     "rate": float(base.float().mean())})
        for direction, force in cells:
            push = CyclicPush([force * c for c in DIRECTIONS[direction]], push_time, a.duration)
            td = E.run_episodes(controller, on_step=push, **run)
            ok = recovered(td, a.steps)
            rows.append({"kind": "push", "direction": direction, "force": force, "slope_deg": None,
                         "episodes": a.episodes, "pushed": int(push.pushed.sum()), "recovered": int(ok.sum()),
                         "rate": float(ok.float().mean())})
            if force == figure_force:
                curves[direction] = around(td, torch.where(push.pushed, push.push_start, float("nan")))
            bar.update()
        for slope in a.slopes:
            ok = recovered(E.run_episodes(controller, **dict(run, task="slope"), slope_deg=slope), a.steps)
            rows.append({"kind": "slope", "direction": None, "force": None, "slope_deg": slope,
                         "episodes": a.episodes, "pushed": 0, "recovered": int(ok.sum()),
                         "rate": float(ok.float().mean())})
            bar.update()
    except (ValueError, FileNotFoundError, CheckpointError) as e:
        bar.close()
        raise SystemExit("error: " + " ".join(str(e).split())) from None
    bar.close()
    stance = sorted({leg for leg in legs if leg})
    print(format_table(rows, a, stance))
    if a.output:
        write(a, rows, curves, push_time, stance, figure_force)


def format_table(rows: list[dict], a: argparse.Namespace, stance: list[str]) -> str:
    """The recovery rates: a force x direction table, the unpushed and the slope rows."""
    cell = {(r["direction"], r["force"]): r["rate"] for r in rows if r["kind"] == "push"}
    lines = [f"push recovery of {a.controller}: {a.episodes} episodes per cell, {a.duration:g} s pushes "
             f"mid-step {a.push_step} of cyclic walking (stance leg: {', '.join(stance) or '-'}); "
             f"recovered = {a.steps} steps without a fall",
             f"{'force (N)':>10}" + "".join(f"{d:>10}" for d in a.directions)]
    for f in a.forces:
        lines.append(f"{f:>10g}" + "".join(f"{cell[d, f]:>10.2f}" for d in a.directions))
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
           "push": {"duration": a.duration, "push_step": a.push_step, "stance_leg": stance,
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
    print(f"wrote {path}, {csv_path}, {png}")


if __name__ == "__main__":
    main()
