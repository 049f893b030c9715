"""The gait report of a rollout, beside human walking: is it a walk?

Ground-reaction and kinematic measures of human gait analysis, from the foot loads and joint
angles after each step, over cyclic walking only (:mod:`b4lc_torch.metrics.episode`
conventions). A foot is *loaded* when its heel + toe normal force reaches :data:`LOAD_THRESHOLD`
(the usual force-plate threshold of ~20 N, so that a toe brushing the ground in swing is not a
stance), debounced: a rigid foot chatters on the ground for a few ms at touch-down and lift-off,
so gaps and contacts shorter than :data:`DEBOUNCE` are merged into the surrounding stance or
swing. :data:`HUMAN_WALK` holds the human values, :data:`WALK_BOUNDS` what counts as a walk for
this biped (:func:`walk_violation`, the PSO's gait term).
"""
from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from b4lc_torch.metrics.cycles import cycle_bounds, heel_strikes
from b4lc_torch.metrics.episode import (
    _foot_load, _masked_mean, _vertical_grf, control_dt, cyclic_walking, episode_mask)
from suites.readings import KNEE, leg_columns

__all__ = [
    "GAIT_KEYS", "GAIT_REPORT_KEYS", "HUMAN_WALK", "WALK_BOUNDS", "LOAD_THRESHOLD", "DEBOUNCE", "KNEE_COLUMNS",
    "flight_fraction", "contact_time", "foot_down", "stance_runs", "swing_runs", "double_support_fraction",
    "stance_fraction", "step_time", "step_length", "peak_grf_bw", "stance_knee_flexion", "swing_knee_flexion",
    "pelvis_excursion", "gait_report", "walk_violation", "is_walk",
]

#: Foot load (N) that counts as a foot on the ground in the gait report.
LOAD_THRESHOLD = 20.0
#: Contacts and gaps shorter than this (s) do not start or end a stance.
DEBOUNCE = 0.03
#: ``joint_pos`` columns of the left and right knee.
KNEE_COLUMNS = leg_columns(KNEE)

#: The gait report (:func:`gait_report`): per episode and as summary means.
GAIT_KEYS = ("flight_fraction", "double_support_fraction", "stance_fraction", "step_time", "step_length",
             "peak_grf_bw", "stance_knee_flexion", "swing_knee_flexion", "pelvis_excursion")
#: The entries that the gait report (:func:`gait_report`) reads besides
#: :data:`~b4lc_torch.metrics.episode.FITNESS_KEYS`: a rollout of ``FITNESS_KEYS + GAIT_REPORT_KEYS``
#: gives every per-episode figure of :func:`~b4lc_torch.metrics.summary.summarise` (the PSO's gait
#: term ``k7``).
GAIT_REPORT_KEYS = ("step_count", ("b4lc", "phase"), ("next", "b4lc", "phase"), ("next", "pelvis_pos"),
                    ("next", "joint_pos"), ("next", "foot_pos"), ("next", "foot_force"), ("next", "foot_grf"))
#: Human level walking at about 1.2 m/s, ``(low, high)`` of typical adult values, beside the gait
#: report. Sources: Winter, *Biomechanics and Motor Control of Human Movement* (4th ed. 2009),
#: ch. 5 and appendix A (step and stride times, stance and double support, knee angles, vertical
#: ground reaction force); Perry & Burnfield, *Gait Analysis* (2nd ed. 2010), ch. 2-4 (stance 60 %,
#: double support 2 x 10 %, knee 15-20 deg loading response and 60-65 deg in swing); Gard &
#: Childress 1997 (vertical pelvis excursion 4-5 cm).
HUMAN_WALK = {
    "flight_fraction": (0.0, 0.0), "double_support_fraction": (0.20, 0.24),
    "stance_fraction": (0.60, 0.62), "step_time": (0.50, 0.58), "step_length": (0.65, 0.75),
    "peak_grf_bw": (1.05, 1.2), "stance_knee_flexion": (0.26, 0.35),
    "swing_knee_flexion": (1.05, 1.13), "pelvis_excursion": (0.04, 0.05),
}
#: What counts as a human-like walk for this biped, per summary key: ``(low, high, scale)`` with
#: ``None`` for an open side; ``scale`` is the size of a violation that costs 1 in
#: :func:`walk_violation` (so bounds in s, rad, BW and fractions weigh alike).
WALK_BOUNDS = {
    "mean_speed": (1.08, 1.32, 0.1), "flight_fraction": (None, 0.02, 0.02),
    "double_support_fraction": (0.12, None, 0.05), "stance_fraction": (0.55, 0.68, 0.05),
    "step_time": (0.45, 0.65, 0.05), "peak_grf_bw": (None, 1.5, 0.2),
    "stance_knee_flexion": (0.1, 0.5, 0.1), "swing_knee_flexion": (None, 1.3, 0.1),
}


# -- gait measures ---------------------------------------------------------------------------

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
    by the heel strikes (:func:`~b4lc_torch.metrics.cycles.heel_strikes`; the walking phases
    debounce a bouncing foot). The measured stance that ``xcom.step_duration`` (the ΔXcom
    reference) should match. NaN without a heel strike in cyclic walking.
    """
    down = _foot_load(td) >= force
    valid = (episode_mask(td) & cyclic_walking(td))[..., None]
    rows = (down & valid).flatten(1).sum(1)
    strikes = (heel_strikes(td) & valid).flatten(1).sum(1)
    seconds = rows * control_dt(td) / strikes.clamp_min(1)
    return torch.where(strikes > 0, seconds, torch.full_like(seconds, float("nan")))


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
    (:func:`~b4lc_torch.metrics.cycles.heel_strikes`)."""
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
    """``[B]`` mean over complete stances of the peak vertical ground reaction force on the stance
    foot (the net force of its contacts, a force plate's reading), in body weights (human walking:
    two peaks of ≈ 1.1-1.2; running ≈ 2.5-3). Not the touch sensors' sum of normal forces
    (``foot_force``, which finds the stances): on rough ground a foot against a structure's walls
    has contacts pushing from opposite sides, whose normal forces add up to tens of body weights
    while the net force stays at 1-4."""
    load = _vertical_grf(td)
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
    """The gait-report measures ``[B]`` (see :data:`GAIT_KEYS`); the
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


# -- is it a walk? ----------------------------------------------------------------------------

def walk_violation(values: dict) -> float:
    """How far a result (an episode row or a summary) is outside :data:`WALK_BOUNDS`: the sum of
    each bound's excess over its scale (0 inside all bounds; a missing value costs 5)."""
    cost = 0.0
    for k, (lo, hi, scale) in WALK_BOUNDS.items():
        v = values.get(k)
        if v is None:
            cost += 5.0
            continue
        cost += (max(0.0, lo - v) if lo is not None else 0.0) / scale
        cost += (max(0.0, v - hi) if hi is not None else 0.0) / scale
    return cost


def is_walk(values: dict) -> bool:
    """Whether a result lies inside every bound of :data:`WALK_BOUNDS`."""
    return walk_violation(values) == 0.0
