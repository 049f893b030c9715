"""Per-step readings of a rollout that every metric shares: the valid rows of each robot's episode,
its walking steps and fall, the 25 ms samples, forward speed, ΔXcom, joint torques and how it fell.

Every function reads a rollout tensordict of batch ``[B, T]`` (B robots, T control steps) as
``env.rollout(...)`` of :class:`~b4lc_torch.envs.BipedEnv` with the :class:`B4LC` policy writes
it. Row ``t`` holds

* at the root: the observation the controller saw at step t (``"com_vel"``, ``"step_count"``,
  ``"time"``), its outputs (``"action"``, ``("b4lc", "delta_xcom")`` [B,T,1],
  ``("b4lc", "lock_hip_torque")`` [B,T,2]) and its state before the step (``("b4lc", "phase")``);
* under ``"next"``: the state after the step (``("next", "b4lc", "phase" | "mode")``,
  ``("next", "step_count")``, ``("next", "time")``) and ``("next", "done" | "terminated")``.

Conventions shared by all metrics:

* **Valid steps** (:func:`episode_mask`): per robot, every step up to and including its first
  ``done``; later rows (an auto-reset robot walking a new episode) are ignored everywhere.
* **25 ms samples** (:func:`sample_mask`): the paper's time step ``i`` (Sec. III-C) and ``t``
  (Sec. IV-C) is 25 ms (:data:`~b4lc_torch.constants.CFV_PERIOD`). Row ``t`` is a sample when
  ``t % k == 0`` with ``k = floor(0.025 / control_dt + 0.5)`` (round half up: 13 rows = 26 ms at
  the 2 ms control step, the same period as the CFV reflex, which acts once its clock reaches
  25 ms), and valid.
* **Forward speed** ``V_i``: world-x CoM velocity ``com_vel[..., 0]`` at the root of row ``t``
  (x is the walking direction, paper Sec. V).
* **Joint torques** come from ``"action"`` (sagittal hips: columns 2 and 8, sagittal ankles:
  columns 4 and 10, :func:`suites.readings.leg_columns`), clipped to the actuator limits if given
  (what MuJoCo applies).

Metrics with no data (no complete cycle, no cyclic walking) are ``NaN``.
"""
from __future__ import annotations

import math
from typing import Sequence

import torch
from tensordict import TensorDictBase

from b4lc_torch.constants import CFV_PERIOD
from b4lc_torch.control.modes import CYCLIC_WALKING
from b4lc_torch.control.phases import LEG_SWING
from suites.biped import DEFAULT_CONTROL_TIMESTEP
from suites.readings import ANKLE_Y, HIP_Y, leg_columns

__all__ = [
    "ANKLE_COLUMNS", "HIP_COLUMNS", "FITNESS_KEYS", "episode_mask", "walking_steps", "fell", "control_dt",
    "sample_stride", "sample_mask", "forward_speed", "delta_xcom", "cyclic_walking", "lock_hip_torque",
    "sagittal_torque", "joint_torques", "mean_speed", "end_peak_speed", "end_swing_contact",
]

#: ``"action"`` columns of the sagittal (y) hip and ankle joints, left then right leg.
HIP_COLUMNS = leg_columns(HIP_Y)
ANKLE_COLUMNS = leg_columns(ANKLE_Y)

#: The rollout entries that :func:`~b4lc_torch.metrics.pso_fitness.fitness` and
#: :func:`~b4lc_torch.metrics.emrl_return.xcom_return` read: a rollout of only these
#: (``rollout.rollout_batch(keys=...)``) is cheaper to stack.
FITNESS_KEYS = ("time", ("next", "time"), ("next", "done"), ("next", "terminated"),
                ("next", "step_count"), ("next", "b4lc", "mode"), "com_vel", ("b4lc", "delta_xcom"),
                ("b4lc", "lock_hip_torque"), "action")
_FALLBACK_DT = DEFAULT_CONTROL_TIMESTEP  # if a tensordict carries no "time"

Limits = tuple[torch.Tensor, torch.Tensor]


def _squeeze(x: torch.Tensor) -> torch.Tensor:
    """``[B, T, 1] -> [B, T]``."""
    return x.squeeze(-1) if x.ndim == 3 and x.shape[-1] == 1 else x


# -- episode bookkeeping ----------------------------------------------------------------------

def episode_mask(td: TensorDictBase) -> torch.Tensor:
    """``[B, T]`` bool: rows up to and including each robot's first ``("next", "done")``."""
    done = _squeeze(td.get(("next", "done"))).to(torch.int64)
    return (done.cumsum(1) - done) == 0


def _last_index(mask: torch.Tensor) -> torch.Tensor:
    return (mask.sum(1) - 1).clamp_min(0)


def walking_steps(td: TensorDictBase) -> torch.Tensor:
    """``s_w`` ``[B]`` (float): ``("next", "step_count")`` (heel strikes counted by the env) at the
    last valid row."""
    steps = _squeeze(td.get(("next", "step_count"))).to(torch.float32)
    last = _last_index(episode_mask(td))
    return steps.gather(1, last[:, None]).squeeze(1)


def fell(td: TensorDictBase) -> torch.Tensor:
    """``[B]`` bool: the episode ended by ``terminated`` (a fall or diverging physics)."""
    term = _squeeze(td.get(("next", "terminated"))).to(torch.bool)
    return (term & episode_mask(td)).any(1)


def control_dt(td: TensorDictBase) -> float:
    """Control time step (s), ``("next", "time") - "time"`` of robot 0's first row (rounded to
    1 µs); 2 ms if the tensordict has no time."""
    if "time" not in td.keys() or ("next", "time") not in td.keys(True):
        return _FALLBACK_DT
    dt = float(td.get(("next", "time"))[0, 0].reshape(-1)[0] - td.get("time")[0, 0].reshape(-1)[0])
    return round(dt, 6) if dt > 0 else _FALLBACK_DT


def sample_stride(dt: float, period: float = CFV_PERIOD) -> int:
    """Rows per sample, ``k = floor(period / dt + 0.5)`` (round half up), at least 1."""
    return max(1, int(math.floor(period / dt + 0.5)))


def sample_mask(td: TensorDictBase, period: float = CFV_PERIOD, dt: float | None = None) -> torch.Tensor:
    """``[B, T]`` bool: valid rows ``t`` with ``t % k == 0`` (:func:`sample_stride`)."""
    mask = episode_mask(td)
    k = sample_stride(control_dt(td) if dt is None else dt, period)
    grid = torch.arange(mask.shape[1], device=mask.device) % k == 0
    return mask & grid


# -- per-step signals -------------------------------------------------------------------------

def forward_speed(td: TensorDictBase) -> torch.Tensor:
    """``[B, T]`` forward (world x) CoM speed ``com_vel[..., 0]`` seen at row t."""
    return td.get("com_vel")[..., 0]


def delta_xcom(td: TensorDictBase) -> torch.Tensor:
    """``[B, T]`` ΔXcom of the Xcom Correction reflex, ``("b4lc", "delta_xcom")``."""
    return _squeeze(td.get(("b4lc", "delta_xcom")))


def cyclic_walking(td: TensorDictBase) -> torch.Tensor:
    """``[B, T]`` bool: ``("next", "b4lc", "mode") == CYCLIC_WALKING`` (the mode set at step t)."""
    return _squeeze(td.get(("next", "b4lc", "mode"))) == CYCLIC_WALKING


def lock_hip_torque(td: TensorDictBase) -> torch.Tensor:
    """``[B, T]`` ``τ^h``: ``|Lock Hip torque|`` summed over both legs."""
    return td.get(("b4lc", "lock_hip_torque")).abs().sum(-1)


def sagittal_torque(td: TensorDictBase) -> torch.Tensor:
    """``[B, T]`` commanded torque at the joints of Table I, ``|τ|`` summed over the sagittal
    hips and ankles of both legs (N m)."""
    return td.get("action")[..., list(HIP_COLUMNS + ANKLE_COLUMNS)].abs().sum(-1)


def _limits(limits) -> Limits | None:
    if limits is None:
        return None
    if hasattr(limits, "space"):  # a TorchRL Bounded spec
        return limits.space.low, limits.space.high
    low, high = limits
    return torch.as_tensor(low), torch.as_tensor(high)


def joint_torques(td: TensorDictBase, columns: Sequence[int], limits=None) -> torch.Tensor:
    """``[B, T, len(columns)]`` commanded torques ``action[..., columns]``, clipped to
    ``limits`` (``(low, high)`` over all actuators, or a bounded action spec) when given."""
    action = td.get("action")
    lim = _limits(limits)
    if lim is not None:
        low, high = (v.to(action) for v in lim)
        if low.ndim == 2:  # [B, n_actuators] of a batched spec -> broadcast over time
            low, high = low[:, None], high[:, None]
        action = torch.maximum(torch.minimum(action, high), low)
    return action[..., list(columns)]


def _foot_load(td: TensorDictBase) -> torch.Tensor:
    """``[B, T, 2]`` heel + toe normal force of each foot after the step (N)."""
    load = td.get(("next", "foot_force"))
    return load.view(*load.shape[:-1], 2, 2).sum(-1)


def _vertical_grf(td: TensorDictBase) -> torch.Tensor:
    """``[B, T, 2]`` vertical ground reaction force on each foot after the step (N): the world-z
    component of the net force of its contacts (``("next", "foot_grf")``)."""
    return td.get(("next", "foot_grf"))[..., [2, 5]]


def _masked_sum(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return torch.where(mask, x, torch.zeros((), dtype=x.dtype, device=x.device)).sum(1)


def _masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    n = mask.sum(1)
    mean = _masked_sum(x, mask) / n.clamp_min(1)
    return torch.where(n > 0, mean, torch.full_like(mean, float("nan")))


def mean_speed(td: TensorDictBase, first_step: int = 5, last_step: int = 30) -> torch.Tensor:
    """``[B]`` mean forward CoM speed over the valid control steps with ``first_step <=
    step_count < last_step`` (root ``"step_count"``: from the ``first_step``-th heel strike to the
    ``last_step``-th or the episode end; steps 5-30: the walk after the 5 flat steps of Fig. 5);
    ``NaN`` if the robot never made ``first_step`` steps."""
    steps = _squeeze(td.get("step_count"))
    keep = episode_mask(td) & (steps >= first_step) & (steps < last_step)
    return _masked_mean(forward_speed(td), keep)


# -- fall diagnosis -----------------------------------------------------------------------------
# How this gait falls on rough ground: the body speeds up (a "runaway", the disturbance CFV is
# meant to reject), then a swing foot meets the ground before it gets ahead of the body.

def _end_window(td: TensorDictBase, seconds: float) -> torch.Tensor:
    """``[B, T]`` bool: the valid rows of the last ``seconds`` s of each robot's episode."""
    mask = episode_mask(td)
    rows = max(1, int(round(seconds / control_dt(td))))
    t = torch.arange(mask.shape[1], device=mask.device)[None]
    return mask & (t > _last_index(mask)[:, None] - rows)


def end_peak_speed(td: TensorDictBase, window: float = 1.0) -> torch.Tensor:
    """``[B]`` highest forward CoM speed (m/s) in the episode's last ``window`` s."""
    speed = forward_speed(td).masked_fill(~_end_window(td, window), float("-inf"))
    return speed.max(1).values


def end_swing_contact(td: TensorDictBase, window: float = 0.8, force: float = 50.0) -> torch.Tensor:
    """``[B]`` seconds in the episode's last ``window`` s during which a leg in leg swing
    (``("next", "b4lc", "phase")``) bore at least ``force`` N (the larger of the two legs): a
    swing foot that hit the ground before getting ahead of the body."""
    swing = _squeeze(td.get(("next", "b4lc", "phase"))) == LEG_SWING
    scuff = swing & (_foot_load(td) >= force) & _end_window(td, window)[..., None]
    return scuff.sum(1).max(-1).values.to(torch.float32) * control_dt(td)
