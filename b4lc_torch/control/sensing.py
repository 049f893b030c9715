"""Sensing: what every unit of B4LC reads, in the robot's heading frame.

The observations of the env (:data:`OBS_KEYS`) become per-leg readings: joint angles and rates,
the pelvis's roll / pitch / yaw and rates, feet, CoM and XcoM split into forward and lateral
components of the heading (yaw) frame, foot loads and ground contact, the thigh and foot angles
to the vertical. :func:`support_share` says how much each leg supports the body, and
:func:`ground_pitch` tracks the incline of the ground from soles lying flat on it.
"""
from __future__ import annotations

import torch

from b4lc_torch.control import phases as P
from suites.readings import ANKLE_Y, HIP_X, HIP_Y, KNEE
OBS_KEYS = ("joint_pos", "joint_vel", "pelvis_rpy", "pelvis_angvel", "com", "com_vel", "xcom",
            "foot_pos", "foot_vel", "foot_force")
#: Time constant (s) of the ground-pitch estimate from the soles lying flat on the ground.
GROUND_TAU = 0.1


def read(obs: dict, contact_force: float) -> dict:
    """The readings of one control step (every entry ``[B, ...]``; ``*_f`` / ``*_l`` are the
    forward / lateral components in the heading frame, per leg ``[B, 2]`` for the feet)."""
    q, qd = obs["joint_pos"], obs["joint_vel"]
    B = q.shape[0]
    leg_q, leg_qd = q[:, :12].view(B, 2, 6), qd[:, :12].view(B, 2, 6)
    rpy, angvel = obs["pelvis_rpy"], obs["pelvis_angvel"]
    roll, pitch, yaw = rpy[:, 0:1], rpy[:, 1:2], rpy[:, 2:3]
    cy, sy = torch.cos(yaw), torch.sin(yaw)
    # World angular velocity and horizontal vectors in the heading (yaw) frame.
    rate = torch.cat([cy * angvel[:, 0:1] + sy * angvel[:, 1:2],
                      -sy * angvel[:, 0:1] + cy * angvel[:, 1:2], angvel[:, 2:3]], -1)

    def heading(v):  # [..., 3] -> (forward, lateral) components in the heading frame
        c_, s_ = (cy[:, 0], sy[:, 0]) if v.dim() == 2 else (cy, sy)
        return c_ * v[..., 0] + s_ * v[..., 1], -s_ * v[..., 0] + c_ * v[..., 1]

    feet_f, feet_l = heading(obs["foot_pos"].view(B, 2, 3))
    com_f, _ = heading(obs["com"])
    vel_f, vel_l = heading(obs["com_vel"])
    xcom_f, xcom_l = heading(obs["xcom"])
    force = obs["foot_force"].view(B, 2, 2)
    thigh = pitch + leg_q[..., HIP_Y]
    thigh_rate = rate[:, 1:2] + leg_qd[..., HIP_Y]
    return {"q": q, "qd": qd, "leg_q": leg_q, "leg_qd": leg_qd, "roll": roll, "pitch": pitch, "yaw": yaw,
            "rate": rate, "feet_f": feet_f, "feet_l": feet_l, "com_f": com_f, "vel_f": vel_f, "vel_l": vel_l,
            "xcom_f": xcom_f, "xcom_l": xcom_l, "force": force, "contact": force.sum(-1) > contact_force,
            "thigh": thigh, "thigh_rate": thigh_rate,
            "side_angle": roll + leg_q[..., HIP_X], "side_rate": rate[:, 0:1] + leg_qd[..., HIP_X],
            "foot_vel_l": heading(obs["foot_vel"].view(B, 2, 3))[1],
            "foot_pitch": thigh + leg_q[..., KNEE] + leg_q[..., ANKLE_Y],
            "foot_rate": thigh_rate + leg_qd[..., KNEE] + leg_qd[..., ANKLE_Y]}


def support_share(phase: torch.Tensor) -> torch.Tensor:
    """Each leg's share ``[B, 2]`` of the support: legs in weight acceptance or stabilization
    share it equally (both, half each, when none does)."""
    support = P.in_stance(phase).float()
    n_support = support.sum(-1, keepdim=True)
    return torch.where(n_support > 0, support / n_support.clamp_min(1), torch.full_like(support, 0.5))


def ground_pitch(force: torch.Tensor, foot_pitch: torch.Tensor, previous: torch.Tensor,
                 contact_force: float, dt: float) -> torch.Tensor:
    """The world pitch of the ground under the feet ``[B, 1]`` (< 0 uphill): a sole loaded at
    heel and toe lies on the ground, and the estimate follows their mean pitch with the time
    constant :data:`GROUND_TAU`; without such a sole it holds ``previous``."""
    flat = (force > 0.5 * contact_force).all(-1).float()
    n_flat = flat.sum(-1, keepdim=True)
    measured = (flat * foot_pitch).sum(-1, keepdim=True) / n_flat.clamp_min(1)
    return torch.where(n_flat > 0, previous + (measured - previous) * (dt / GROUND_TAU), previous)
