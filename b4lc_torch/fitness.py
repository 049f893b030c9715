"""Metrics of B4LC rollouts, computed once for PSO fitness, EM-RL reward, evaluation and figures.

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
  (Sec. IV-C) is 25 ms. Row ``t`` is a sample when ``t % k == 0`` with
  ``k = floor(0.025 / control_dt + 0.5)`` (round half up: 13 rows = 26 ms at the 2 ms control
  step, the same period as the CFV reflex, which acts once its clock reaches 25 ms), and valid.
* **Forward speed** ``V_i``: world-x CoM velocity ``com_vel[..., 0]`` at the root of row ``t``
  (x is the walking direction, paper Sec. V).
* **Heel strike** (:func:`heel_strikes`) of leg ``l`` at row ``t``: the walking phase of the leg
  switches to ``WEIGHT_ACCEPTANCE`` during step ``t`` (``("next","b4lc","phase")[t, l] == 0`` and
  ``("b4lc","phase")[t, l] != 0``). A **gait cycle** of leg ``l`` is the rows
  ``[h_j, h_{j+1})`` between two consecutive heel strikes of that leg; only complete cycles (both
  heel strikes valid) count. Per-cycle metrics pool the cycles of both legs.
* **Joint torques** come from ``"action"`` (sagittal hips: columns 2 and 8, sagittal ankles:
  columns 4 and 10, see ``suites.readings.JOINTS``), clipped to the actuator limits if given (what
  MuJoCo applies).

Metrics with no data (no complete cycle, no cyclic walking) are ``NaN``.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey

from b4lc_torch.control.modes import CYCLIC_WALKING
from b4lc_torch.control.phases import LEG_SWING, WEIGHT_ACCEPTANCE
from b4lc_torch.objectives.emrl import CONTROL_DT as SAMPLE_PERIOD
from b4lc_torch.objectives.emrl import episode_return, reward_from_xcom

__all__ = [
    "ANKLE_COLUMNS", "HIP_COLUMNS", "SAMPLE_PERIOD", "V_REF", "FITNESS_KEYS", "GAIT_REPORT_KEYS",
    "episode_mask", "walking_steps", "fell", "control_dt", "sample_stride", "sample_mask",
    "forward_speed", "delta_xcom", "cyclic_walking", "lock_hip_torque", "sagittal_torque",
    "flight_fraction", "contact_time",
    "fitness_terms", "fitness", "xcom_rewards", "xcom_return", "xcom_return_per_step",
    "joint_torques", "heel_strikes", "gait_cycles", "cycle_bounds", "per_cycle_sum",
    "ankle_torque_per_cycle", "hip_torque_per_cycle", "xcom_deviation_per_cycle",
    "velocity_deviation_pct", "mean_speed", "table1", "normalised_cycle",
    "LOAD_THRESHOLD", "DEBOUNCE", "KNEE_COLUMNS", "foot_down", "stance_runs", "swing_runs", "double_support_fraction",
    "stance_fraction", "step_time", "step_length", "peak_grf_bw", "stance_knee_flexion",
    "swing_knee_flexion", "pelvis_excursion", "gait_report",
]

#: Reference walking speed of the paper (Sec. VI-A), m/s.
V_REF = 1.2
#: ``"action"`` columns of the sagittal (y) hip and ankle joints, left then right leg.
HIP_COLUMNS = (2, 8)
ANKLE_COLUMNS = (4, 10)
#: The rollout entries that :func:`fitness` and :func:`xcom_return` read: a rollout of only
#: these (``evaluation.rollout_batch(keys=...)``) is cheaper to stack.
FITNESS_KEYS = ("time", ("next", "time"), ("next", "done"), ("next", "terminated"),
                ("next", "step_count"), ("next", "b4lc", "mode"), "com_vel", ("b4lc", "delta_xcom"),
                ("b4lc", "lock_hip_torque"), "action")
#: The entries that the gait report (:func:`gait_report`) reads besides :data:`FITNESS_KEYS`:
#: a rollout of ``FITNESS_KEYS + GAIT_REPORT_KEYS`` gives every per-episode figure of
#: ``evaluation.summarise`` (the PSO's gait term ``k7``).
GAIT_REPORT_KEYS = ("step_count", ("b4lc", "phase"), ("next", "b4lc", "phase"), ("next", "pelvis_pos"),
                    ("next", "joint_pos"), ("next", "foot_pos"), ("next", "foot_force"))
_FALLBACK_DT = 0.002  # suites.biped.DEFAULT_CONTROL_TIMESTEP, if a tensordict carries no "time"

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


def sample_stride(dt: float, period: float = SAMPLE_PERIOD) -> int:
    """Rows per sample, ``k = floor(period / dt + 0.5)`` (round half up), at least 1."""
    return max(1, int(math.floor(period / dt + 0.5)))


def sample_mask(td: TensorDictBase, period: float = SAMPLE_PERIOD, dt: float | None = None) -> torch.Tensor:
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


def _foot_load(td: TensorDictBase) -> torch.Tensor:
    """``[B, T, 2]`` heel + toe normal force of each foot after the step (N)."""
    load = td.get(("next", "foot_force"))
    return load.view(*load.shape[:-1], 2, 2).sum(-1)


def flight_fraction(td: TensorDictBase, force: float = 1.0) -> torch.Tensor:
    """``[B]`` fraction of the episode's cyclic-walking rows in which neither foot touches the
    ground (heel + toe normal force of both feet below ``force`` N, ``("next", "foot_force")``).

    0 for walking (a foot is always down); a run has flight phases. NaN without cyclic walking.
    """
    airborne = (_foot_load(td) < force).all(-1)
    return _masked_mean(airborne.to(torch.float32), episode_mask(td) & cyclic_walking(td))


def contact_time(td: TensorDictBase, force: float = 1.0) -> torch.Tensor:
    """``[B]`` ground contact time per step (s) in cyclic walking: the rows in which a foot
    touches the ground (heel + toe normal force >= ``force`` N), summed over both feet, divided
    by the heel strikes (:func:`heel_strikes`; the walking phases debounce a bouncing foot). The
    measured stance that ``xcom.step_duration`` (the ΔXcom reference) should match. NaN without a
    heel strike in cyclic walking.
    """
    down = _foot_load(td) >= force
    valid = (episode_mask(td) & cyclic_walking(td))[..., None]
    rows = (down & valid).flatten(1).sum(1)
    strikes = (heel_strikes(td) & valid).flatten(1).sum(1)
    seconds = rows * control_dt(td) / strikes.clamp_min(1)
    return torch.where(strikes > 0, seconds, torch.full_like(seconds, float("nan")))


def _masked_sum(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return torch.where(mask, x, torch.zeros((), dtype=x.dtype, device=x.device)).sum(1)


def _masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    n = mask.sum(1)
    mean = _masked_sum(x, mask) / n.clamp_min(1)
    return torch.where(n > 0, mean, torch.full_like(mean, float("nan")))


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


# -- PSO fitness, Eqs. (5)-(9) ------------------------------------------------------------------

def fitness_terms(td: TensorDictBase, v_ref: float = V_REF, dt: float | None = None) -> TensorDict:
    """The fitness terms of Eqs. (6)-(9), ``[B]`` each, in a TensorDict with ``walking_steps``,
    ``fell``, ``n_samples`` (valid 25 ms samples) and ``n_cyclic`` (those in cyclic walking).

    * ``f1 = s_w`` (Eq. 6): :func:`walking_steps`.
    * ``f2 = Σ_i |ΔXcom_i| / s_w`` (Eq. 7): sum over all valid 25 ms samples (standing and walking
      initiation included); the denominator is ``max(s_w, 1)`` so a robot that never steps gets
      its plain accumulated deviation instead of a division by zero.
    * ``f3 = Σ_i (V_ref - V_i)^2 / i_t`` (Eq. 8): over the valid 25 ms samples *in cyclic walking
      mode*, ``i_t`` their number. The robot starts by standing still and shifting its weight
      (~1 s at ~0 m/s, by design and the same for every particle); counting those samples would add
      a near-constant ``V_ref^2`` penalty diluted by the episode length, mixing f3 with f1, and
      PSO only changes LP and AHS, which act in cyclic walking. No cyclic-walking sample:
      ``f3 = V_ref^2`` (the deviation of a robot that does not walk).
    * ``f4 = Σ_i τ^h_i / i_t`` (Eq. 9): mean over *all* valid control steps of the Lock Hip
      braking torque ``|τ_LH,left| + |τ_LH,right|`` (N m). Lock Hip fires in short bursts at the
      end of the swing, so every control step is used rather than the 25 ms grid.
    * ``f5`` (not in the paper; weight ``k5`` of :func:`fitness`, 0 by default):
      ``Σ_i τ^s_i / s_w``, the :func:`sagittal_torque` (N m) accumulated over the valid 25 ms
      samples per walking step, i.e. Table I's two torque columns (accumulated per cycle = two
      steps) as one effort term. In this controller Lock Hip is a PD reflex whose torque (f4)
      hardly depends on the motor patterns, so f4 alone does not make PSO prefer less torque;
      per step rather than per second, so a slower cadence does not look cheaper.
    * ``f6`` (not in the paper; weight ``k6``, 0 by default): ``(V_ref - mean_i V_i)^2`` over
      f3's samples, the squared error of the mean speed that Table I's velocity deviation
      measures. f3 is mostly the speed's swing within each step (≈ 0.04 (m/s)^2 on a walk, of
      which a 0.04 m/s slower mean adds 0.0016), so f3 alone hardly tells the swarm the mean
      speed is off. No cyclic-walking sample: ``V_ref^2``.
    """
    mask = episode_mask(td)
    samples = sample_mask(td, dt=dt)
    s_w = walking_steps(td)
    f2 = _masked_sum(delta_xcom(td).abs(), samples) / s_w.clamp_min(1.0)
    cyc = samples & cyclic_walking(td)
    speed = forward_speed(td)
    n_cyc = cyc.sum(1)
    walked = n_cyc > 0
    not_walked = torch.full_like(s_w, float(v_ref) ** 2)  # f3 and f6 of a robot that never walks
    f3 = torch.where(walked, _masked_sum((v_ref - speed) ** 2, cyc) / n_cyc.clamp_min(1), not_walked)
    f6 = torch.where(walked, (v_ref - _masked_sum(speed, cyc) / n_cyc.clamp_min(1)) ** 2, not_walked)
    f4 = _masked_sum(lock_hip_torque(td), mask) / mask.sum(1).clamp_min(1)
    f5 = _masked_sum(sagittal_torque(td), samples) / s_w.clamp_min(1.0)
    return TensorDict({"f1": s_w.clone(), "f2": f2, "f3": f3.to(s_w.dtype), "f4": f4.to(s_w.dtype),
                       "f5": f5.to(s_w.dtype), "f6": f6.to(s_w.dtype),
                       "walking_steps": s_w, "fell": fell(td), "n_samples": samples.sum(1),
                       "n_cyclic": n_cyc}, batch_size=s_w.shape)


def fitness(td: TensorDictBase, k1: float = 1.0, k2: float = 1.0, k3: float = 1.0, k4: float = 1.0,
            k5: float = 0.0, k6: float = 0.0, v_ref: float = V_REF, dt: float | None = None) -> TensorDict:
    """Eq. (5), ``F = k1 f1 - k2 f2 - k3 f3 - k4 f4`` per robot (higher is better), ``- k5 f5``
    when the effort term is on (``k5`` > 0) and ``- k6 f6`` when the mean-speed term is
    (``k6`` > 0): the :func:`fitness_terms` TensorDict ``[B]`` plus ``"fitness"``."""
    out = fitness_terms(td, v_ref=v_ref, dt=dt)
    out.set("fitness", k1 * out["f1"] - k2 * out["f2"] - k3 * out["f3"] - k4 * out["f4"]
            - k5 * out["f5"] - k6 * out["f6"])
    return out


# -- EM-RL reward, Eqs. (11), (14) ----------------------------------------------------------------

def xcom_rewards(td: TensorDictBase, k: float, dt: float | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. (14) at the 25 ms samples: ``(r [B, S], valid [B, S])`` with ``r = exp(-k |ΔXcom|)``
    (:func:`~b4lc_torch.objectives.emrl.reward_from_xcom`) at rows ``0, k_s, 2 k_s, ...``
    (:func:`sample_stride`), ``valid`` marking samples inside the episode."""
    stride = sample_stride(control_dt(td) if dt is None else dt)
    r = reward_from_xcom(delta_xcom(td)[:, ::stride], k)
    return r, episode_mask(td)[:, ::stride]


def xcom_return(td: TensorDictBase, k: float, dt: float | None = None) -> torch.Tensor:
    """Eq. (11), ``R(e) = Σ_t r(t)`` ``[B]`` over the valid 25 ms samples
    (:func:`~b4lc_torch.objectives.emrl.episode_return` of :func:`xcom_rewards`)."""
    r, valid = xcom_rewards(td, k, dt=dt)
    return episode_return(r, valid, dim=1)


def xcom_return_per_step(td: TensorDictBase, k: float, dt: float | None = None) -> torch.Tensor:
    """Eq. (11) counted per walking step rather than per 25 ms sample, beyond the paper: the mean
    reward ``r(t)`` over the valid samples times the episode's walking steps ``[B]``. The same
    30 steps earn the same return in a faster gait (Eq. (11)'s sum over time pays a slow one
    more), and a fall still loses the steps it did not walk. A fall before the first heel strike
    counts half a step: the return stays > 0, as Eq. (12)'s weighting by R needs, and below one
    step's."""
    r, valid = xcom_rewards(td, k, dt=dt)
    mean = episode_return(r, valid, dim=1) / valid.sum(1).clamp_min(1)
    return mean * walking_steps(td).to(mean.dtype).clamp_min(0.5)


# -- gait cycles and Table I -----------------------------------------------------------------------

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


def heel_strikes(td: TensorDictBase) -> torch.Tensor:
    """``[B, T, 2]`` bool: leg l's phase becomes ``WEIGHT_ACCEPTANCE`` during (valid) step t. The
    phase before the step is ``("b4lc", "phase")``; without it, the previous row's next phase."""
    nxt = td.get(("next", "b4lc", "phase"))
    if ("b4lc", "phase") in td.keys(True):
        prev = td.get(("b4lc", "phase"))
    else:
        prev = torch.cat([torch.full_like(nxt[:, :1], WEIGHT_ACCEPTANCE), nxt[:, :-1]], 1)
    return (nxt == WEIGHT_ACCEPTANCE) & (prev != WEIGHT_ACCEPTANCE) & episode_mask(td)[..., None]


def gait_cycles(td: TensorDictBase) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Per robot ``(left, right)``: the row indices of each leg's heel strikes (int64, sorted)."""
    hs = heel_strikes(td)
    return [tuple(torch.nonzero(hs[b, :, l]).flatten() for l in range(2)) for b in range(hs.shape[0])]


def cycle_bounds(td: TensorDictBase, legs: Sequence[int] = (0, 1)) -> list[list[tuple[int, int, int]]]:
    """Per robot the complete gait cycles ``(start, end, leg)`` (rows ``[start, end)``) of the
    given legs, sorted by start."""
    out = []
    for strikes in gait_cycles(td):
        cycles = [(int(s), int(e), l) for l in legs
                  for s, e in zip(strikes[l][:-1].tolist(), strikes[l][1:].tolist())]
        out.append(sorted(cycles))
    return out


def per_cycle_sum(td: TensorDictBase, signal: torch.Tensor, sampled: bool = True,
                  dt: float | None = None) -> torch.Tensor:
    """``[B]`` mean over the complete gait cycles (both legs pooled) of ``Σ signal`` over the rows
    of the cycle (only the 25 ms sample rows if ``sampled``); ``NaN`` without a complete cycle."""
    keep = sample_mask(td, dt=dt) if sampled else episode_mask(td)
    x = torch.where(keep, signal, torch.zeros((), dtype=signal.dtype, device=signal.device))
    csum = torch.cat([torch.zeros_like(x[:, :1]), x.cumsum(1)], 1)  # csum[:, t] = Σ_{u<t} x[:, u]
    out = torch.full((x.shape[0],), float("nan"), dtype=x.dtype)
    for b, cycles in enumerate(cycle_bounds(td)):
        if cycles:
            out[b] = torch.stack([csum[b, e] - csum[b, s] for s, e, _ in cycles]).mean()
    return out


def ankle_torque_per_cycle(td: TensorDictBase, limits=None, dt: float | None = None) -> torch.Tensor:
    """Table I "accumulated ankle torque during one cycle" (N m) ``[B]``: per gait cycle,
    ``Σ_samples (|τ_ankle_y,left| + |τ_ankle_y,right|)`` at the 25 ms samples, averaged over the
    complete cycles."""
    tau = joint_torques(td, ANKLE_COLUMNS, limits).abs().sum(-1)
    return per_cycle_sum(td, tau, dt=dt)


def hip_torque_per_cycle(td: TensorDictBase, limits=None, dt: float | None = None) -> torch.Tensor:
    """Table I "accumulated hip torque during one cycle" (N m) ``[B]``: as
    :func:`ankle_torque_per_cycle` for the sagittal hips (``hip_y``)."""
    tau = joint_torques(td, HIP_COLUMNS, limits).abs().sum(-1)
    return per_cycle_sum(td, tau, dt=dt)


def xcom_deviation_per_cycle(td: TensorDictBase, dt: float | None = None) -> torch.Tensor:
    """Table I "accumulated ΔXcom during one cycle" (m) ``[B]``: per gait cycle
    ``Σ_samples |ΔXcom|`` at the 25 ms samples, averaged over the complete cycles."""
    return per_cycle_sum(td, delta_xcom(td).abs(), dt=dt)


def velocity_deviation_pct(td: TensorDictBase, v_ref: float = V_REF, window: float = 10.0,
                           dt: float | None = None) -> torch.Tensor:
    """Table I "velocity deviation during 10 seconds" (%) ``[B]``:
    ``|mean(V) - V_ref| / V_ref * 100``, ``V`` the forward CoM speed at every valid control step
    of the first ``window`` s of cyclic walking (rows from the first one in cyclic walking mode,
    ``round(window / dt)`` of them, or as many as the episode has); ``NaN`` without cyclic walking."""
    dt = control_dt(td) if dt is None else dt
    cyc = cyclic_walking(td) & episode_mask(td)
    T = cyc.shape[1]
    first = torch.where(cyc.any(1), cyc.to(torch.int64).argmax(1), torch.full_like(cyc[:, 0], T, dtype=torch.int64))
    t = torch.arange(T, device=cyc.device)
    win = cyc & (t[None] >= first[:, None]) & (t[None] < first[:, None] + round(window / dt))
    mean = _masked_mean(forward_speed(td), win)
    return (mean - v_ref).abs() / v_ref * 100.0


def mean_speed(td: TensorDictBase, first_step: int = 5, last_step: int = 30) -> torch.Tensor:
    """``[B]`` mean forward CoM speed over the valid control steps with ``first_step <=
    step_count < last_step`` (root ``"step_count"``: from the ``first_step``-th heel strike to the
    ``last_step``-th or the episode end; steps 5-30: the walk after the 5 flat steps of Fig. 5);
    ``NaN`` if the robot never made ``first_step`` steps."""
    steps = _squeeze(td.get("step_count"))
    keep = episode_mask(td) & (steps >= first_step) & (steps < last_step)
    return _masked_mean(forward_speed(td), keep)


def table1(td: TensorDictBase, v_ref: float = V_REF, limits=None, dt: float | None = None) -> TensorDict:
    """The Table I metrics ``[B]``: ``ankle_torque_per_cycle``, ``hip_torque_per_cycle``,
    ``velocity_deviation_pct``, ``xcom_deviation_per_cycle``."""
    return TensorDict({
        "ankle_torque_per_cycle": ankle_torque_per_cycle(td, limits, dt=dt),
        "hip_torque_per_cycle": hip_torque_per_cycle(td, limits, dt=dt),
        "velocity_deviation_pct": velocity_deviation_pct(td, v_ref, dt=dt),
        "xcom_deviation_per_cycle": xcom_deviation_per_cycle(td, dt=dt),
    }, batch_size=td.batch_size[:1])


def normalised_cycle(td: TensorDictBase, key_fn: Callable[[TensorDictBase], torch.Tensor] | NestedKey,
                     n_points: int = 100, legs: Sequence[int] = (0, 1)) -> dict:
    """Resample a per-step signal onto the gait-cycle phase 0-100 % (Fig. 8).

    ``key_fn(td)`` (or ``td.get(key_fn)`` for a key) is ``[B, T]`` or per leg ``[B, T, 2]``; a
    cycle of leg l uses column l of a per-leg signal. Each complete cycle ``[h_j, h_{j+1}]`` of the
    ``legs`` is sampled at ``n_points`` phases ``p = linspace(0, 1)`` by linear interpolation at
    the fractional row ``h_j + p (h_{j+1} - h_j)`` (every control step, not the 25 ms grid).

    Returns a dict: ``"phase"`` [n_points] in %, ``"cycles"`` (per robot ``[n_cycles, n_points]``),
    ``"mean"`` / ``"min"`` / ``"max"`` [B, n_points] over each robot's cycles (NaN rows without a
    cycle) and ``"pooled"``: ``{"mean", "min", "max"}`` [n_points] over all robots' cycles.
    """
    x = key_fn(td) if callable(key_fn) else td.get(key_fn)
    x = _squeeze(x).to(torch.float32)
    per_leg = x.ndim == 3
    p = torch.linspace(0.0, 1.0, n_points)
    B = x.shape[0]
    cycles, stats = [], {s: torch.full((B, n_points), float("nan")) for s in ("mean", "min", "max")}
    for b, bounds in enumerate(cycle_bounds(td, legs)):
        rows = []
        for s, e, l in bounds:
            sig = x[b, :, l] if per_leg else x[b]
            pos = s + p * (e - s)
            lo = pos.floor().long().clamp(max=sig.shape[0] - 1)
            hi = (lo + 1).clamp(max=sig.shape[0] - 1)
            w = pos - lo.to(pos.dtype)
            rows.append(sig[lo] * (1 - w) + sig[hi] * w)
        c = torch.stack(rows) if rows else torch.empty(0, n_points)
        cycles.append(c)
        if rows:
            stats["mean"][b], stats["min"][b], stats["max"][b] = c.mean(0), c.min(0).values, c.max(0).values
    allc = torch.cat(cycles) if cycles else torch.empty(0, n_points)
    nan = torch.full((n_points,), float("nan"))
    pooled = ({"mean": allc.mean(0), "min": allc.min(0).values, "max": allc.max(0).values}
              if allc.shape[0] else {"mean": nan, "min": nan.clone(), "max": nan.clone()})
    return {"phase": p * 100.0, "cycles": cycles, **stats, "pooled": pooled}


# -- gait report: is it a walk? ---------------------------------------------------------------
# Ground-reaction and kinematic measures of human gait analysis, from the foot loads and joint
# angles after each step, over cyclic walking only. A foot is *loaded* when its heel + toe
# normal force reaches LOAD_THRESHOLD (the usual force-plate threshold of ~20 N, so that a toe
# brushing the ground in swing is not a stance), debounced: a rigid foot chatters on the ground
# for a few ms at touch-down and lift-off, so gaps and contacts shorter than DEBOUNCE are merged
# into the surrounding stance or swing.

#: Foot load (N) that counts as a foot on the ground in the gait report.
LOAD_THRESHOLD = 20.0
#: Contacts and gaps shorter than this (s) do not start or end a stance.
DEBOUNCE = 0.03
#: ``joint_pos`` columns of the left and right knee (``suites.readings.JOINTS``).
KNEE_COLUMNS = (3, 9)


def _gait_rows(td: TensorDictBase) -> torch.Tensor:
    """``[B, T]`` valid rows of cyclic walking."""
    return episode_mask(td) & cyclic_walking(td)


def _runs(mask: torch.Tensor) -> list[tuple[int, int]]:
    """``[start, end)`` of each run of True in a 1-D bool tensor."""
    edges = torch.diff(mask.to(torch.int8), prepend=mask.new_zeros(1, dtype=torch.int8),
                       append=mask.new_zeros(1, dtype=torch.int8))
    starts, ends = torch.nonzero(edges == 1).flatten(), torch.nonzero(edges == -1).flatten()
    return list(zip(starts.tolist(), ends.tolist()))


def _debounce(mask: torch.Tensor, rows: int) -> torch.Tensor:
    """A 1-D bool tensor with its interior False runs, then its True runs, shorter than ``rows``
    flipped."""
    out = mask.clone()
    for s, e in _runs(~out):
        if 0 < s and e < len(out) and e - s < rows:
            out[s:e] = True
    for s, e in _runs(out):
        if e - s < rows:
            out[s:e] = False
    return out


def foot_down(td: TensorDictBase, force: float = LOAD_THRESHOLD, debounce: float = DEBOUNCE) -> torch.Tensor:
    """``[B, T, 2]`` bool: the foot is on the ground (load >= ``force`` N, debounced over
    ``debounce`` s, see :data:`DEBOUNCE`)."""
    loaded = _foot_load(td) >= force
    rows = max(1, int(round(debounce / control_dt(td))))
    return torch.stack([torch.stack([_debounce(loaded[b, :, leg], rows) for leg in range(2)], -1)
                        for b in range(loaded.shape[0])])


def stance_runs(td: TensorDictBase, force: float = LOAD_THRESHOLD,
                down: torch.Tensor | None = None) -> list[list[tuple[int, int, int]]]:
    """Per robot the complete stances ``(start, end, leg)``: runs of rows ``[start, end)`` in which
    the foot is loaded, bounded on both sides by unloaded rows of cyclic walking (a stance cut by
    the start of cyclic walking or the episode end is incomplete and left out). ``down``: the
    :func:`foot_down` mask if already computed."""
    rows, loaded = _gait_rows(td), foot_down(td, force) if down is None else down
    out = []
    for b in range(rows.shape[0]):
        stances = []
        for leg in range(2):
            for s, e in _runs(loaded[b, :, leg]):
                if s > 0 and e < rows.shape[1] and rows[b, s - 1] and rows[b, e]:
                    stances.append((s, e, leg))
        out.append(sorted(stances))
    return out


def swing_runs(td: TensorDictBase, force: float = LOAD_THRESHOLD,
               stances: list | None = None) -> list[list[tuple[int, int, int]]]:
    """Per robot the complete swings ``(start, end, leg)``: the unloaded rows between two stances
    of the same leg (:func:`stance_runs`, or ``stances`` if already computed)."""
    out = []
    for per_robot in stance_runs(td, force) if stances is None else stances:
        swings = []
        for leg in range(2):
            own = [(s, e) for s, e, l in per_robot if l == leg]
            swings += [(e0, s1, leg) for (_, e0), (s1, _) in zip(own[:-1], own[1:])]
        out.append(sorted(swings))
    return out


def _mean_over(values: list[list[float]]) -> torch.Tensor:
    """``[B]`` mean of each robot's list (NaN for an empty one)."""
    return torch.tensor([sum(v) / len(v) if v else float("nan") for v in values], dtype=torch.float32)


def double_support_fraction(td: TensorDictBase, force: float = LOAD_THRESHOLD,
                            down: torch.Tensor | None = None) -> torch.Tensor:
    """``[B]`` share of cyclic walking with both feet loaded (human walking ≈ 0.2)."""
    both = (foot_down(td, force) if down is None else down).all(-1)
    return _masked_mean(both.to(torch.float32), _gait_rows(td))


def stance_fraction(td: TensorDictBase, force: float = LOAD_THRESHOLD,
                    down: torch.Tensor | None = None) -> torch.Tensor:
    """``[B]`` loaded time / stride time per leg, the mean of both legs over cyclic walking
    (human walking ≈ 0.6; a run < 0.5)."""
    share = (foot_down(td, force) if down is None else down).to(torch.float32)
    rows = _gait_rows(td)
    return 0.5 * (_masked_mean(share[..., 0], rows) + _masked_mean(share[..., 1], rows))


def step_time(td: TensorDictBase) -> torch.Tensor:
    """``[B]`` mean time (s) between successive heel strikes of either leg in cyclic walking
    (:func:`heel_strikes`)."""
    hs = heel_strikes(td) & _gait_rows(td)[..., None]
    dt = control_dt(td)
    gaps = []
    for b in range(hs.shape[0]):
        rows = torch.nonzero(hs[b].any(-1)).flatten()
        gaps.append((torch.diff(rows).to(torch.float32) * dt).tolist())
    return _mean_over(gaps)


def step_length(td: TensorDictBase) -> torch.Tensor:
    """``[B]`` mean forward (world x) distance (m) from the trailing foot to the striking foot at
    each heel strike of cyclic walking (sole centres, ``("next", "foot_pos")``)."""
    hs = heel_strikes(td) & _gait_rows(td)[..., None]
    feet_x = td.get(("next", "foot_pos"))[..., [0, 3]]
    lengths = []
    for b in range(hs.shape[0]):
        rows, legs = torch.nonzero(hs[b], as_tuple=True)
        lengths.append((feet_x[b, rows, legs] - feet_x[b, rows, 1 - legs]).tolist())
    return _mean_over(lengths)


def peak_grf_bw(td: TensorDictBase, body_weight: float, force: float = LOAD_THRESHOLD,
                stances: list | None = None) -> torch.Tensor:
    """``[B]`` mean over complete stances of the peak normal force under the stance foot, in body
    weights (human walking: two peaks of ≈ 1.1-1.2; running ≈ 2.5-3)."""
    load = _foot_load(td)
    stances = stance_runs(td, force) if stances is None else stances
    peaks = [[float(load[b, s:e, leg].max()) / body_weight for s, e, leg in per_robot]
             for b, per_robot in enumerate(stances)]
    return _mean_over(peaks)


def _knee(td: TensorDictBase) -> torch.Tensor:
    return td.get(("next", "joint_pos"))[..., list(KNEE_COLUMNS)]


def stance_knee_flexion(td: TensorDictBase, force: float = LOAD_THRESHOLD,
                        stances: list | None = None) -> torch.Tensor:
    """``[B]`` mean over complete stances of the peak knee flexion (rad) in the first half of the
    stance (the weight-acceptance knee flexion of human gait, ≈ 0.26-0.35 rad)."""
    knee = _knee(td)
    stances = stance_runs(td, force) if stances is None else stances
    peaks = [[float(knee[b, s:s + max(1, (e - s) // 2), leg].max()) for s, e, leg in per_robot]
             for b, per_robot in enumerate(stances)]
    return _mean_over(peaks)


def swing_knee_flexion(td: TensorDictBase, force: float = LOAD_THRESHOLD,
                       swings: list | None = None) -> torch.Tensor:
    """``[B]`` mean over complete swings of the peak knee flexion (rad) in swing (human ≈ 1.05-1.13)."""
    knee = _knee(td)
    swings = swing_runs(td, force) if swings is None else swings
    peaks = [[float(knee[b, s:e, leg].max()) for s, e, leg in per_robot] for b, per_robot in enumerate(swings)]
    return _mean_over(peaks)


def pelvis_excursion(td: TensorDictBase) -> torch.Tensor:
    """``[B]`` mean over the complete gait cycles of the left leg in cyclic walking of the pelvis's
    vertical range (max - min height, m) within the cycle (human walking ≈ 0.04-0.05 m)."""
    z = td.get(("next", "pelvis_pos"))[..., 2]
    rows = _gait_rows(td)
    ranges = [[float(z[b, s:e].max() - z[b, s:e].min()) for s, e, _ in cycles if rows[b, s:e].all()]
              for b, cycles in enumerate(cycle_bounds(td, legs=(0,)))]
    return _mean_over(ranges)


def gait_report(td: TensorDictBase, body_weight: float) -> TensorDict:
    """The gait-report measures ``[B]`` (see :data:`b4lc_torch.evaluation.GAIT_KEYS`); the
    debounced contacts and the stances and swings found in them are computed once for all."""
    down = foot_down(td)
    stances = stance_runs(td, down=down)
    return TensorDict({
        "flight_fraction": flight_fraction(td),
        "double_support_fraction": double_support_fraction(td, down=down),
        "stance_fraction": stance_fraction(td, down=down),
        "step_time": step_time(td),
        "step_length": step_length(td),
        "peak_grf_bw": peak_grf_bw(td, body_weight, stances=stances),
        "stance_knee_flexion": stance_knee_flexion(td, stances=stances),
        "swing_knee_flexion": swing_knee_flexion(td, swings=swing_runs(td, stances=stances)),
        "pelvis_excursion": pelvis_excursion(td),
    }, batch_size=td.batch_size[:1])
