"""The stimulus pattern generators (SPGs) of B4LC (paper Fig. 1): the locomotion modes stimulate
the walking SPG of each leg, which switches its five walking phases; the active mode and phases
say which motor patterns and reflexes are stimulated in this control step.
"""
from __future__ import annotations

import torch
from torch import nn

from b4lc_torch.control import modes as M
from b4lc_torch.control import phases as P


class StimulusPatternGenerator(nn.Module):
    """Locomotion modes (:class:`~b4lc_torch.control.modes.LocomotionModes`) over the walking
    phases of both legs (:class:`~b4lc_torch.control.phases.WalkingPhases`).

    ``forward(state, readings, swing_target)`` returns the next mode and phases with their
    clocks (``mode``, ``mode_time`` [B, 1]; ``phase``, ``phase_time``, ``leg_clock`` [B, 2]) and
    the stimulation of this step (:func:`stimulation`).
    """

    def __init__(self, modes: dict, phases: dict, swing_duration: float, dt: float):
        super().__init__()
        self.modes = M.LocomotionModes(**modes)
        self.phases = P.WalkingPhases(**phases, swing_duration=swing_duration)
        self.dt = float(dt)

    def forward(self, s: dict, r: dict, swing_target: torch.Tensor) -> dict:
        dt, phase = self.dt, s["phase"]
        next_phase = self.phases(phase, s["phase_time"], s["leg_clock"], r["contact"], r["thigh"], swing_target,
                                 r["feet_f"] - r["com_f"][:, None])
        mode, next_phase = self.modes(s["mode"][:, 0], s["mode_time"][:, 0], phase, next_phase)
        mode = mode[:, None]
        changed = next_phase != phase
        phase_time = torch.where(changed, torch.zeros_like(s["phase_time"]), s["phase_time"] + dt)
        restart = changed & ((next_phase == P.WEIGHT_ACCEPTANCE) | (next_phase == P.LEG_SWING))
        leg_clock = torch.where(restart, torch.zeros_like(phase_time), s["leg_clock"] + dt)
        mode_time = torch.where(mode != s["mode"], torch.zeros_like(s["mode_time"]), s["mode_time"] + dt)
        return {"mode": mode, "mode_time": mode_time, "phase": next_phase, "phase_time": phase_time,
                "leg_clock": leg_clock, **stimulation(mode, next_phase)}


def stimulation(mode: torch.Tensor, phase: torch.Tensor) -> dict:
    """Boolean masks of the active mode ``[B, 1]`` and phases ``[B, 2]``: ``standing``,
    ``walking``, ``cyclic`` (float), the five phases ``wa``, ``pr``, ``st``, ``ls``, ``hs``, and
    ``stance`` (weight acceptance, stabilization) and ``swing`` (leg swing, heel strike)."""
    wa, pr, st = phase == P.WEIGHT_ACCEPTANCE, phase == P.PROPULSION, phase == P.STABILIZATION
    ls, hs = phase == P.LEG_SWING, phase == P.HEEL_STRIKE
    standing = mode == M.STANDING
    return {"standing": standing, "walking": ~standing, "initiation": mode == M.INITIATION,
            "cyclic": (mode == M.CYCLIC_WALKING).float(),
            "wa": wa, "pr": pr, "st": st, "ls": ls, "hs": hs, "stance": wa | st, "swing": ls | hs}
