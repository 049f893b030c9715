"""Coarse PSO search over B4LC reflex gains (not the motor patterns), on flat ground.

    python scripts/tune_reflexes.py --particles 12 --seeds 2 --seconds 12 --iterations 40

How the ``hand_tuned`` preset's reflex gains were searched (the motor patterns, the subject of
the paper's PSO, stay as set by hand). Every robot of one batched env runs its own gains: B4LC
accepts ``[B, 1]`` tensors for the preset values it reads in ``forward``. Each gain is searched
within ±40 % (at least ±0.05) of the preset's value; a particle's fitness is the forward distance
its robots walk in ``--seconds`` (capped at what walking at V_ref covers, so that running away
does not pay), plus 10 for reaching 30 steps upright, averaged over ``--seeds`` noise seeds
(fresh seeds each iteration). ``--cfv off`` searches gains for walking without the CFV reflex
(the PSO protocol of the motor patterns). ``--flight-weight w`` subtracts ``w`` times the
episode's flight fraction (cyclic walking with no foot down, :func:`b4lc_torch.fitness.
flight_fraction`), to search towards a walk rather than a run; ``--speed-weight w`` subtracts
``w`` times |mean speed over steps 5-30 - V_ref| (m/s; V_ref for a robot that never got there).
Writes the best gains as JSON.
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time

import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from b4lc_torch.control import B4LC, load_config  # noqa: E402
from b4lc_torch.control.presets import make_cfv  # noqa: E402
from b4lc_torch.evaluation import run_episodes  # noqa: E402
from b4lc_torch.fitness import episode_mask, fell, flight_fraction, mean_speed, walking_steps  # noqa: E402
from b4lc_torch.optim import ParticleSwarm, make_inertia  # noqa: E402

GAINS = [
    "foot_placement.theta0", "foot_placement.c_v", "foot_placement.kp_swing", "foot_placement.kd_swing",
    "foot_placement.kp", "foot_placement.kd", "foot_placement.lat_offset", "foot_placement.kp_lat",
    "foot_placement.kd_lat", "knee.swing_angle", "knee.kp_swing", "knee.kp_extend", "knee.kp_stance",
    "knee.acceptance_angle", "posture.pitch_ref", "posture.kp_pitch", "ankle.kp_stance",
    "ankle.swing_foot_pitch", "cfv.kp", "cfv.ki", "foot_placement.c_d", "posture.kp_yaw",
    "posture.kd_yaw", "foot_placement.kp_yaw", "foot_placement.kd_yaw",
]


def get(cfg: dict, key: str):
    section, name = key.split(".")
    return cfg[section][name]


def evaluate(base: dict, gains: torch.Tensor, seeds: int, seconds: float, seed: int,
             cfv: str | None = None, names: list[str] = GAINS, task: str = "walk",
             max_height: float | None = None, flight_weight: float = 0.0,
             speed_weight: float = 0.0) -> torch.Tensor:
    """Fitness of each row of ``gains`` [P, G] (the values of ``names``): mean over ``seeds``
    robots of distance + success - ``flight_weight`` * flight fraction - ``speed_weight`` *
    speed error."""
    cfg = copy.deepcopy(base)
    for j, key in enumerate(names):
        section, name = key.split(".")
        cfg[section][name] = gains[:, j].repeat_interleave(seeds).float()[:, None]
    policy = B4LC(cfg, make_cfv(cfg, cfv), compile=True)
    td = run_episodes(policy, task, episodes=len(gains) * seeds, seed=seed, steps=30,
                      time_limit=seconds, max_height=max_height)
    mask = episode_mask(td)
    last = mask.long().cumsum(1).argmax(1)
    x = td["next", "com"][..., 0]
    distance = (x.gather(1, last[:, None])[:, 0] - x[:, 0]).clamp(max=policy.v_ref * (seconds - 1.0))
    success = ((walking_steps(td) >= 30) & ~fell(td)).float()
    flight = flight_fraction(td).nan_to_num(1.0)  # no cyclic walking: as bad as all flight
    speed_error = (mean_speed(td, first_step=5, last_step=30) - policy.v_ref).abs().nan_to_num(policy.v_ref)
    fitness = distance + 10.0 * success - flight_weight * flight - speed_weight * speed_error
    return fitness.view(len(gains), seeds).mean(1).double()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", default="hand_tuned")
    p.add_argument("--particles", type=int, default=12)
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--seconds", type=float, default=12.0)
    p.add_argument("--iterations", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cfv", default=None, help="pi | off (default: the preset's cfv.kind)")
    p.add_argument("--gains", nargs="+", default=GAINS, help="section.key values to search")
    p.add_argument("--task", default="walk", choices=["walk", "rough"])
    p.add_argument("--max-height", type=float, default=None, help="rough only (m)")
    p.add_argument("--flight-weight", type=float, default=0.0, help="penalty per unit flight fraction")
    p.add_argument("--speed-weight", type=float, default=0.0, help="penalty per m/s of speed error")
    p.add_argument("--output", default="outputs/tune_reflexes/best.json")
    a = p.parse_args()
    base = load_config(a.preset)
    x0 = torch.tensor([float(get(base, k)) for k in a.gains], dtype=torch.float64)
    half = torch.maximum(0.4 * x0.abs(), torch.full_like(x0, 0.05))
    pso = ParticleSwarm(x0 - half, x0 + half, n_particles=a.particles, seed=a.seed, vmax_fraction=0.2,
                        inertia=make_inertia("linear", n_iterations=a.iterations, w_start=0.8, w_end=0.4))
    os.makedirs(os.path.dirname(a.output) or ".", exist_ok=True)
    for it in range(a.iterations):
        t0 = time.time()
        fitness = evaluate(base, pso.ask(), a.seeds, a.seconds, seed=a.seed + 1000 * (it + 1), cfv=a.cfv,
                           names=a.gains, task=a.task, max_height=a.max_height,
                           flight_weight=a.flight_weight, speed_weight=a.speed_weight)
        pso.tell(fitness)
        print(f"iteration {it}: best {float(pso.best_fitness):.2f}, this {float(fitness.max()):.2f} max "
              f"/ {float(fitness.mean()):.2f} mean ({time.time() - t0:.0f} s)", flush=True)
        with open(a.output, "w") as f:
            json.dump(dict(zip(a.gains, pso.best_position.tolist())), f, indent=1)


if __name__ == "__main__":
    main()
