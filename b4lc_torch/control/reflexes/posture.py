"""Trunk posture: the supporting hips keep the pelvis upright (pitch, roll, yaw) and cancel the
reaction torques of the free hips."""
from __future__ import annotations

import torch


def trunk_posture(pitch: torch.Tensor, roll: torch.Tensor, yaw: torch.Tensor, rate: torch.Tensor,
                  pitch_ref: torch.Tensor | float, gains: dict) -> torch.Tensor:
    """Trunk pitch / roll / yaw reflex: the hip torques ``[B, 3]`` (hip_x, hip_z, hip_y) that the
    supporting legs must apply to keep the pelvis upright. Angles are ``[B, 1]``, ``rate`` the
    ``[B, 3]`` roll/pitch/yaw rates in the heading frame.

    A hip torque acts with the opposite sign on the pelvis, so the pelvis is driven by
    ``-(kp * error + kd * rate)``.
    """
    return torch.cat([
        gains["kp_roll"] * roll + gains["kd_roll"] * rate[:, 0:1],
        gains["kp_yaw"] * yaw + gains["kd_yaw"] * rate[:, 2:3],
        gains["kp_pitch"] * (pitch - pitch_ref) + gains["kd_pitch"] * rate[:, 1:2],
    ], dim=-1)


def support_weights(stance: torch.Tensor, propulsion: torch.Tensor, contact: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """``(support, weight)`` ``[B, 2]``: the legs that carry the trunk posture torque (those in
    stance; without one, a propelling leg on the ground) and their equal shares of it."""
    support = torch.where(stance.any(-1, keepdim=True), stance, propulsion & contact).float()
    return support, support / support.sum(-1, keepdim=True).clamp_min(1)


def posture_torques(trunk: torch.Tensor, free: torch.Tensor, support: torch.Tensor, weight: torch.Tensor
                    ) -> torch.Tensor:
    """The hip torques ``[B, 2, 3]`` of the posture reflex: each supporting hip its ``weight`` of
    the trunk torque ``trunk`` [B, 3] less the torques ``free`` [B, 2, 3] of the hips that do not
    support (their reaction on the pelvis)."""
    return weight[..., None] * (trunk[:, None, :] - (free * (1 - support)[..., None]).sum(1, keepdim=True))
