"""The ankle reflexes: swing foot pitch, stance compliance, the level sole (roll) and, with both
feet on the ground, the standing balance on the XcoM."""
from __future__ import annotations

import torch

from b4lc_torch.control.reflexes.pd import pd


def ankle_reflex(swing: torch.Tensor, stabilization: torch.Tensor, propulsion: torch.Tensor,
                 foot_pitch: torch.Tensor, foot_rate: torch.Tensor, ankle: torch.Tensor,
                 ankle_rate: torch.Tensor, an: dict) -> torch.Tensor:
    """Sagittal ankle torque ``[B, 2]``: the swing foot held at ``swing_foot_pitch`` to the ground
    (world pitch about +y: > 0 toe down, < 0 toe up for a heel strike), the stance ankle compliant
    about a reference angle (the centre of pressure rolls from heel to toe as the shank rotates
    over the foot).

    The reference is the angle that keeps the shank upright (0) in weight acceptance and, unless
    set otherwise, through the rest of stance. Optional per phase, as in human gait: in
    stabilization ``stance_angle`` (< 0, dorsi-flexed: the shank rotates freely over the foot up
    to it, then the plantar-flexors load up, the second rocker), in propulsion ``propel_angle``
    (> 0, plantar-flexed) with stiffness ``kp_propel``, so that the spring pushes with Leg Propel
    instead of holding the foot flat against it."""
    swing_ankle = pd(an["kp_swing"], an["kd_swing"], an["swing_foot_pitch"] - foot_pitch, foot_rate)
    reference = torch.where(propulsion, an.get("propel_angle", 0.0),
                            torch.where(stabilization, an.get("stance_angle", 0.0), 0.0))
    kp = torch.where(propulsion, an.get("kp_propel", an["kp_stance"]), an["kp_stance"])
    stance_ankle = pd(kp, an["kd_stance"], reference - ankle, ankle_rate)
    return torch.where(swing, swing_ankle, stance_ankle)


def foot_roll(side_angle: torch.Tensor, side_rate: torch.Tensor, ankle_x: torch.Tensor,
              ankle_x_rate: torch.Tensor, an: dict) -> torch.Tensor:
    """Frontal ankle torque ``[B, 2]`` that keeps each sole level (world roll 0)."""
    return pd(an["kp_roll"], an["kd_roll"], -(side_angle + ankle_x), side_rate + ankle_x_rate)


def standing_balance(double: torch.Tensor, initiating: torch.Tensor, feet_forward: torch.Tensor,
                     feet_lateral: torch.Tensor, xcom_forward: torch.Tensor, xcom_lateral: torch.Tensor,
                     stance_leg: torch.Tensor, an: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """Standing balance with both feet down (standing, the weight shift of walking initiation):
    ``(ankle_y, hip_x)`` torques ``[B, 1]``, the same at both legs, that put the XcoM over a target.

    Sagittally an ankle strategy towards ``standing_offset`` ahead of the mid-feet, leaning
    ``initiation_lean`` further forward as walking initiation ramps in (``initiating`` 0 -> 1);
    laterally a hip strategy (a 10 cm wide foot cannot roll the body sideways: both legs tilt so
    that the pelvis moves ``weight_shift`` of the way over the stance foot).
    """
    target_f = feet_forward.mean(-1, keepdim=True) + an["standing_offset"] + initiating * an["initiation_lean"]
    shift = 0.5 + initiating * an["weight_shift"] * (stance_leg - 0.5)
    target_l = (shift * feet_lateral).sum(-1, keepdim=True)
    ankle_y = double * 0.5 * an["standing_gain"] * (xcom_forward - target_f)
    hip_x = -double * 0.5 * an["lateral_gain"] * (target_l - xcom_lateral)
    return ankle_y, hip_x
