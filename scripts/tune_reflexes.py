"""Batched PSO search over B4LC preset values (reflex gains, phase switches, motor patterns).

    python scripts/tune_reflexes.py --preset hand_tuned --particles 16 --seeds 2 --iterations 30
    python scripts/tune_reflexes.py --preset hand_tuned --gait-weight 2 \\
        --range knee.extend_after=0.05:0.3 phases.min_swing=0.2:0.45 --output outputs/tune/walk.yaml

How the reflex gains of the ``hand_tuned`` preset were searched (the paper's PSO of the motor
patterns is ``scripts/train.py trainer=pso``). Every robot of one batched env runs its own values:
B4LC accepts ``[B, 1]`` tensors for the preset values it reads per step, and motor-pattern
parameters ``motor_patterns.params.<i>`` go in as per-robot ``("b4lc", "motor_params")``. Each
value is searched within ``--range key=low:high`` or else within ±40 % (at least ±0.05) of the
preset's value; an optional preset key the preset leaves out (e.g. ``phases.min_double_support``)
is searched within its ``--range``. A particle's fitness, averaged over ``--seeds`` robots on
fresh seeds each iteration, is the forward distance walked in ``--seconds`` (capped at what walking at V_ref
covers, so that running away does not pay) + 10 for 30 steps upright, minus

* ``--gait-weight w`` times the episode's distance from a human-like walk
  (:func:`b4lc_torch.metrics.gait.walk_violation` of its gait report: flight, double support,
  stance share, step time, force peaks, knee angles, speed);
* ``--flight-weight w`` times the flight fraction, ``--speed-weight w`` times |speed - V_ref|;
* ``--table1-weight w`` times the mean of the episode's four Table I columns (torque per cycle of
  ankles and hips, velocity deviation, ΔXcom), each relative to the preset's own value (measured
  first, on ``--seeds`` x 4 robots of other seeds): what the PSO of the motor patterns improves,
  here with any reflex gain free.

``--task rough --max-height h`` searches on rough ground. Writes the best values as a complete
preset YAML (``--output``, with the command in its header), or as JSON for a ``.json`` path.
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time

import torch
from tqdm import tqdm

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from b4lc_torch import evaluation as E  # noqa: E402
from b4lc_torch import metrics as M  # noqa: E402
from b4lc_torch.control import B4LC, load_config  # noqa: E402
from b4lc_torch.control.presets import OPTIONAL_KEYS, write_preset  # noqa: E402
from b4lc_torch.control.reflexes.cfv import make_cfv  # noqa: E402
from b4lc_torch.metrics import episode_mask, fell, flight_fraction, mean_speed, walking_steps  # noqa: E402
from b4lc_torch.metrics.table1 import table1  # noqa: E402
from b4lc_torch.optim import ParticleSwarm, make_inertia  # noqa: E402

GAINS = [
    "foot_placement.theta0", "foot_placement.c_v", "foot_placement.kp_swing", "foot_placement.kd_swing",
    "foot_placement.kp", "foot_placement.kd", "foot_placement.lat_offset", "foot_placement.kp_lat",
    "foot_placement.kd_lat", "knee.swing_angle", "knee.kp_swing", "knee.kp_extend", "knee.kp_stance",
    "knee.acceptance_angle", "posture.pitch_ref", "posture.kp_pitch", "ankle.kp_stance",
    "ankle.swing_foot_pitch", "cfv.kp", "cfv.ki", "foot_placement.c_d", "posture.kp_yaw",
    "posture.kd_yaw", "foot_placement.kp_yaw", "foot_placement.kd_yaw",
]
MOTOR = "motor_patterns.params."


def get(cfg: dict, key: str) -> float:
    """The preset value of ``section.name`` or ``motor_patterns.params.<i>``."""
    if key.startswith(MOTOR):
        return float(cfg["motor_patterns"]["params"][int(key[len(MOTOR):])])
    section, name = key.split(".")
    return float(cfg[section][name])


def with_values(base: dict, names: list[str], values: torch.Tensor) -> tuple[dict, torch.Tensor | None]:
    """``base`` with ``names`` set to the columns of ``values`` [B, G] (one row per robot), and
    the per-robot motor-pattern parameters [B, 6] if any are searched."""
    cfg = copy.deepcopy(base)
    motor = None
    for j, key in enumerate(names):
        column = values[:, j].float()[:, None]
        if key.startswith(MOTOR):
            if motor is None:
                motor = torch.tensor(base["motor_patterns"]["params"], dtype=torch.float32).repeat(len(values), 1)
            motor[:, int(key[len(MOTOR):])] = column[:, 0]
        else:
            section, name = key.split(".")
            cfg[section][name] = column
    return cfg, motor


def episodes(base: dict, names: list[str], values: torch.Tensor, seconds: float, seed: int, *,
             cfv: str | None, task: str, max_height: float | None):
    """``(policy, rollout)``: one episode per row of ``values`` [B, G] (robot i seeded ``seed + i``)."""
    cfg, motor = with_values(base, names, values)
    policy = B4LC(cfg, make_cfv(cfg, cfv), compile=True)
    inputs = None if motor is None else {("b4lc", "motor_params"): motor}
    return policy, E.run_episodes(policy, task, episodes=len(values), seed=seed, steps=30, time_limit=seconds,
                                  max_height=max_height, inputs=inputs)


def evaluate(base: dict, gains: torch.Tensor, seeds: int, seconds: float, seed: int,
             cfv: str | None = None, names: list[str] = GAINS, task: str = "walk",
             max_height: float | None = None, flight_weight: float = 0.0,
             speed_weight: float = 0.0, gait_weight: float = 0.0, table1_weight: float = 0.0,
             table1_base: torch.Tensor | None = None) -> torch.Tensor:
    """Fitness of each row of ``gains`` [P, G] (the values of ``names``): the mean over ``seeds``
    robots of distance + success - the penalties (see the module docstring); ``table1_base``
    [4]: the Table I columns the ``table1_weight`` term is relative to."""
    policy, td = episodes(base, names, gains.repeat_interleave(seeds, 0), seconds, seed, cfv=cfv, task=task,
                          max_height=max_height)
    mask = episode_mask(td)
    last = mask.long().cumsum(1).argmax(1)
    x = td["next", "com"][..., 0]
    distance = (x.gather(1, last[:, None])[:, 0] - x[:, 0]).clamp(max=policy.v_ref * (seconds - 1.0))
    success = ((walking_steps(td) >= 30) & ~fell(td)).float()
    flight = flight_fraction(td).nan_to_num(1.0)  # no cyclic walking: as bad as all flight
    speed_error = (mean_speed(td, first_step=5, last_step=30) - policy.v_ref).abs().nan_to_num(policy.v_ref)
    gait = torch.zeros_like(distance)
    if gait_weight:  # the gait report only when it is weighed (it loops over every stance)
        gait = M.episode_walk_violations(td, v_ref=policy.v_ref).to(distance.dtype)
    table1 = torch.zeros_like(distance)
    if table1_weight:
        table1 = (table1_columns(td) / table1_base).nan_to_num(TABLE1_FALLBACK).mean(-1).to(distance.dtype)
    fitness = (distance + 10.0 * success - flight_weight * flight - speed_weight * speed_error
               - gait_weight * gait - table1_weight * table1)
    return fitness.view(len(gains), seeds).mean(1).double()


TABLE1_FALLBACK = 2.0  # an episode without a Table I value (no cyclic walking) counts as twice the preset's


def table1_columns(td) -> torch.Tensor:
    """``[B, 4]`` Table I columns (:data:`~b4lc_torch.metrics.table1.TABLE1_KEYS`) of each episode, as
    ``evaluate.py`` measures them (torques clipped to the actuator limits)."""
    metrics = table1(td, limits=M.actuator_limits())
    return torch.stack([metrics[k].double() for k in M.TABLE1_KEYS], -1)


def preset_table1(base: dict, names: list[str], robots: int, seconds: float, seed: int, **kwargs) -> torch.Tensor:
    """``[4]`` the preset's own Table I columns: the NaN-skipping mean over ``robots`` episodes."""
    own = torch.tensor([get(base, k) for k in names], dtype=torch.float64)[None].expand(robots, -1)
    return table1_columns(episodes(base, names, own, seconds, seed, **kwargs)[1]).nanmean(0)


def search_bounds(base: dict, names: list[str], ranges: dict[str, tuple[float, float]]):
    """``(low, high)`` [G] of the search: ``ranges`` where given, else ±40 % (at least ±0.05) of
    the preset's value."""
    low, high = torch.zeros(len(names), dtype=torch.float64), torch.zeros(len(names), dtype=torch.float64)
    for j, k in enumerate(names):
        if k in ranges:
            low[j], high[j] = ranges[k]
        else:
            x0 = get(base, k)
            half = max(0.4 * abs(x0), 0.05)
            low[j], high[j] = x0 - half, x0 + half
    return low, high


def parse_ranges(items: list[str]) -> dict[str, tuple[float, float]]:
    ranges = {}
    for item in items:
        try:
            key, span = item.split("=")
            lo, hi = (float(v) for v in span.split(":"))
        except ValueError:
            raise SystemExit(f"error: --range {item!r}: expected section.key=low:high") from None
        if not lo < hi:
            raise SystemExit(f"error: --range {item!r}: low must be below high")
        ranges[key] = (lo, hi)
    return ranges


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", default="hand_tuned")
    p.add_argument("--particles", type=int, default=12)
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--seconds", type=float, default=12.0)
    p.add_argument("--iterations", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cfv", default=None, help="pi | off (default: the preset's cfv.kind)")
    p.add_argument("--gains", nargs="+", default=None,
                   help="section.key (or motor_patterns.params.<i>) values to search (default: "
                        "the --range keys, else the reflex gains)")
    p.add_argument("--range", nargs="+", default=[], metavar="KEY=LOW:HIGH", help="absolute search ranges")
    p.add_argument("--task", default="walk", choices=["walk", "rough"])
    p.add_argument("--max-height", type=float, default=None, help="rough only (m)")
    p.add_argument("--flight-weight", type=float, default=0.0, help="penalty per unit flight fraction")
    p.add_argument("--speed-weight", type=float, default=0.0, help="penalty per m/s of speed error")
    p.add_argument("--gait-weight", type=float, default=0.0, help="penalty per unit of walk_violation")
    p.add_argument("--table1-weight", type=float, default=0.0,
                   help="penalty per unit of the mean Table I column relative to the preset's")
    p.add_argument("--output", default="outputs/tune_reflexes/best.yaml")
    a = p.parse_args()
    base = load_config(a.preset)
    ranges = parse_ranges(a.range)
    names = a.gains or list(ranges) or GAINS
    for k in names:
        try:
            get(base, k)
        except (KeyError, ValueError, IndexError):
            section, _, name = k.partition(".")
            if not (k in ranges and name in OPTIONAL_KEYS.get(section, ())):
                raise SystemExit(f"error: {k!r} is not a value of preset {a.preset!r} "
                                 "(an optional key needs its --range)") from None
    low, high = search_bounds(base, names, ranges)
    pso = ParticleSwarm(low, high, n_particles=a.particles, seed=a.seed, vmax_fraction=0.2,
                        inertia=make_inertia("linear", n_iterations=a.iterations, w_start=0.8, w_end=0.4))
    os.makedirs(os.path.dirname(a.output) or ".", exist_ok=True)
    command = "python scripts/tune_reflexes.py " + " ".join(sys.argv[1:])
    table1_base = None
    if a.table1_weight:
        table1_base = preset_table1(base, names, 4 * a.seeds, a.seconds, seed=a.seed, cfv=a.cfv,
                                    task=a.task, max_height=a.max_height)
        print("preset's Table I columns:", dict(zip(M.TABLE1_KEYS, table1_base.tolist())))
    bar = tqdm(range(a.iterations), desc="tune_reflexes", unit="it")
    for it in bar:
        t0 = time.time()
        fitness = evaluate(base, pso.ask(), a.seeds, a.seconds, seed=a.seed + 1000 * (it + 1), cfv=a.cfv,
                           names=names, task=a.task, max_height=a.max_height, flight_weight=a.flight_weight,
                           speed_weight=a.speed_weight, gait_weight=a.gait_weight,
                           table1_weight=a.table1_weight, table1_base=table1_base)
        pso.tell(fitness)
        bar.set_postfix(best=f"{float(pso.best_fitness):.2f}", max=f"{float(fitness.max()):.2f}",
                        mean=f"{float(fitness.mean()):.2f}", s=f"{time.time() - t0:.0f}")
        best = dict(zip(names, pso.best_position.tolist()))
        if a.output.endswith(".json"):
            with open(a.output, "w") as f:
                json.dump(best, f, indent=1)
        else:
            cfg, _ = with_values(base, names, pso.best_position[None])
            for k, v in best.items():
                if k.startswith(MOTOR):
                    cfg["motor_patterns"]["params"][int(k[len(MOTOR):])] = float(v)
                else:
                    section, name = k.split(".")
                    cfg[section][name] = float(v)
            write_preset(cfg, a.output, header=f"Searched from {a.preset}: {command}\n"
                                                f"(best fitness {float(pso.best_fitness):.2f} after {it + 1} iterations)")


if __name__ == "__main__":
    main()
