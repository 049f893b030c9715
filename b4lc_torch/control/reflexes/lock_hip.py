"""Lock Hip and the sagittal hip of the swing leg: Active Hip Swing guided to the placement
target, stopped there by Lock Hip at the end of the swing."""
from __future__ import annotations

import torch

from b4lc_torch.control.reflexes.pd import pd


def lock_hip(target: torch.Tensor, thigh: torch.Tensor, thigh_rate: torch.Tensor, kp: float,
             kd: float) -> torch.Tensor:
    """Lock Hip: stops the hip flexion of the swing leg at the target thigh angle (end of swing).

    Its (mostly positive, i.e. extending) braking torque is the tau^h of fitness term f4, Eq. (9).
    """
    return pd(kp, kd, target - thigh, thigh_rate)


def swing_hip(leg_swing: torch.Tensor, heel_strike: torch.Tensor, tau_ahs: torch.Tensor,
              swing_target: torch.Tensor, thigh: torch.Tensor, thigh_rate: torch.Tensor,
              fp: dict, phase_time: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Sagittal hip torque of the swing leg ``[B, 2]`` and the Lock Hip part of it.

    In leg swing Active Hip Swing (``tau_ahs``) drives the thigh and a soft pull (``kp_swing``,
    ``kd_swing``) guides it towards the target, flexed at least to ``clearance_angle`` (foot
    clearance at any speed); in heel strike Lock Hip holds it at the placement target, or, with
    ``retraction`` set, draws the target back by that many rad/s of ``phase_time`` in heel strike
    (late-swing leg retraction: a foot that meets the ground late lands nearer the body).
    """
    lock_target = swing_target
    if fp.get("retraction") is not None:
        lock_target = swing_target + fp["retraction"] * phase_time
    tau_lh = torch.where(heel_strike, lock_hip(lock_target, thigh, thigh_rate, fp["kp"], fp["kd"]),
                         torch.zeros_like(thigh))
    flexed = torch.minimum(swing_target, torch.as_tensor(-fp["clearance_angle"]))
    guide = pd(fp["kp_swing"], fp["kd_swing"], flexed - thigh, thigh_rate)
    hip_y = torch.where(leg_swing, tau_ahs + guide, tau_lh)
    return torch.where(leg_swing | heel_strike, hip_y, torch.zeros_like(thigh)), tau_lh
