"""Locomotion modes, the top layer of B4LC (paper Section I): standing, walking initiation and
cyclic walking. Cyclic walking is activated after walking initiation, when the first swing leg
strikes the ground.
"""
from __future__ import annotations

import torch
from torch import nn

from b4lc_torch.control.phases import LEG_SWING, STABILIZATION, WEIGHT_ACCEPTANCE

STANDING, INITIATION, CYCLIC_WALKING = range(3)
MODE_NAMES = ("standing", "walking_initiation", "cyclic_walking")


class LocomotionModes(nn.Module):
    """Mode switching; stimulates the walking SPG of each leg.

    * standing -> walking initiation after ``standing_time`` s;
    * walking initiation first shifts the weight onto the stance leg for ``shift_time`` s (both
      legs held in weight acceptance), then lifts the first swing leg straight into leg swing
      (a Leg Propel push from beside the body would throw it sideways) and puts the other leg
      into stabilization;
    * walking initiation -> cyclic walking at the first heel strike.
    """

    def __init__(self, standing_time: float, shift_time: float, first_swing_leg: str):
        super().__init__()
        if first_swing_leg not in ("left", "right"):
            raise ValueError(f"modes.first_swing_leg must be 'left' or 'right', got {first_swing_leg!r}")
        self.standing_time, self.shift_time = float(standing_time), float(shift_time)
        first = torch.tensor([LEG_SWING, STABILIZATION])
        self.register_buffer("initial_phases", first if first_swing_leg == "left" else first.flip(0))
        self.register_buffer("stance_leg", (self.initial_phases == STABILIZATION).float())

    def forward(self, mode: torch.Tensor, mode_time: torch.Tensor, phase: torch.Tensor,
                next_phase: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mode, phase)`` after this control step; ``mode`` and ``mode_time`` are ``[B]``."""
        initiation = mode == INITIATION
        hold = (mode == STANDING) | (initiation & (mode_time < self.shift_time))
        first_step = (initiation & (mode_time >= self.shift_time)
                      & (phase == WEIGHT_ACCEPTANCE).all(-1))
        next_phase = torch.where(hold[:, None], torch.full_like(phase, WEIGHT_ACCEPTANCE), next_phase)
        next_phase = torch.where(first_step[:, None], self.initial_phases.expand_as(phase), next_phase)
        struck = ((next_phase == WEIGHT_ACCEPTANCE) & (phase != WEIGHT_ACCEPTANCE)).any(-1)
        new_mode = torch.where((mode == STANDING) & (mode_time >= self.standing_time),
                               torch.full_like(mode, INITIATION), mode)
        new_mode = torch.where(initiation & struck, torch.full_like(mode, CYCLIC_WALKING), new_mode)
        return new_mode, next_phase
