"""Stimulus pattern generators and the five walking phases of each leg (paper Section I, Fig. 1).

Per leg the walking SPG cycles through

    WEIGHT_ACCEPTANCE -> STABILIZATION -> PROPULSION -> LEG_SWING -> HEEL_STRIKE -> ...

switched by kinematic and kinetic events (foot contact forces, thigh angle, the other leg's
phase), with phase-time limits only as safeguards. Index 0 (weight acceptance) is also the state
of a standing robot, so a zero-initialised state is a robot standing on both feet.
"""
from __future__ import annotations

import torch
from torch import nn

WEIGHT_ACCEPTANCE, PROPULSION, STABILIZATION, LEG_SWING, HEEL_STRIKE = range(5)
PHASE_NAMES = ("weight_acceptance", "propulsion", "stabilization", "leg_swing", "heel_strike")


def in_stance(phase: torch.Tensor) -> torch.Tensor:
    """Phases in which the leg supports the body (weight acceptance, stabilization)."""
    return (phase == WEIGHT_ACCEPTANCE) | (phase == STABILIZATION)


def in_swing(phase: torch.Tensor) -> torch.Tensor:
    return (phase == LEG_SWING) | (phase == HEEL_STRIKE)


class WalkingPhases(nn.Module):
    """Event-driven phase switching for both legs, vectorised over the batch.

    Events (all ``[B, 2]``, one column per leg):
      * ``contact``: heel + toe normal force above the contact threshold (kinetic);
      * ``thigh``: thigh angle from vertical in the sagittal plane, > 0 behind the hip (kinematic);
      * ``swing_target``: the Lock Hip target angle of the swing leg;
      * ``foot_ahead``: how far each foot is ahead of the centre of mass (kinematic).

    Transitions:
      * weight acceptance -> stabilization: the other leg has left the ground (leg swing);
      * stabilization -> propulsion: the other leg has struck the ground (double support), or the
        thigh is ``propel_angle`` behind the body while the other leg swings (push-off starts in
        late single support, so Leg Propel acts before and through the double support);
      * propulsion -> leg swing: the foot leaves the ground, or after ``max_propulsion`` s while
        the other leg supports the body (optionally once it has done so for ``min_double_support``
        s: a push-off that began in single support does not drop the whole weight onto a leg
        that has just landed);
      * leg swing -> heel strike: after ``min_swing`` s once the thigh is within
        ``lock_margin`` of its target, or when the Active Hip Swing pattern has ended;
      * leg swing / heel strike -> weight acceptance: foot contact after ``min_swing`` s with the
        foot at least ``landing_offset`` m ahead of the centre of mass, or any contact once
        ``max_swing`` s have passed. A negative ``landing_offset`` (the presets: -0.2 m) lets a
        foot that meets raised ground early, under or just behind the body, land there: the
        "lowering strategy" of human stumble recovery (Eng et al. 1994), after which the other
        leg swings to catch the body. A foot that had to get ahead first would stay stuck on the
        bump with the body pivoting over it, the main cause of falls on rough ground
        (docs/experiments/gait_tuning.md, "Landing rule"). Only a toe scuffing far behind the body does not
        end the swing.
    """

    def __init__(self, propel_angle: float, max_propulsion: float, min_swing: float,
                 lock_margin: float, landing_offset: float, max_swing: float,
                 swing_duration: float, min_double_support: float = 0.0):
        super().__init__()
        self.min_double_support = min_double_support
        self.landing_offset, self.max_swing = landing_offset, max_swing
        self.propel_angle, self.max_propulsion = propel_angle, max_propulsion
        self.min_swing, self.lock_margin, self.swing_duration = min_swing, lock_margin, swing_duration

    def forward(self, phase: torch.Tensor, phase_time: torch.Tensor, leg_clock: torch.Tensor,
                contact: torch.Tensor,
                thigh: torch.Tensor, swing_target: torch.Tensor, foot_ahead: torch.Tensor) -> torch.Tensor:
        """The next phase of each leg ``[B, 2]`` (int64). ``phase_time`` is the time in the current
        phase, ``leg_clock`` the time since the leg's last heel strike or lift-off."""
        other = phase.flip(-1)
        new = phase.clone()
        wa_to_st = (phase == WEIGHT_ACCEPTANCE) & (other == LEG_SWING)
        st_to_pr = (phase == STABILIZATION) & ((other == WEIGHT_ACCEPTANCE)
                                               | ((thigh > self.propel_angle) & in_swing(other)))
        handed_over = (phase_time > self.max_propulsion) & (leg_clock.flip(-1) >= self.min_double_support)
        pr_to_ls = (phase == PROPULSION) & (~contact | handed_over) & in_stance(other)
        swung = leg_clock > self.min_swing  # time since lift-off, across leg swing and heel strike
        ls_to_hs = (phase == LEG_SWING) & swung & ((thigh < swing_target + self.lock_margin)
                                                   | (phase_time > self.swing_duration))
        landed = in_swing(phase) & swung & contact & ((foot_ahead > self.landing_offset)
                                                      | (leg_clock > self.max_swing))
        new[wa_to_st] = STABILIZATION
        new[st_to_pr] = PROPULSION
        new[pr_to_ls] = LEG_SWING
        new[ls_to_hs] = HEEL_STRIKE
        new[landed] = WEIGHT_ACCEPTANCE
        return new
