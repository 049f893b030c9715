"""Reflexes: feedback units of B4LC (paper Section IV-A), vectorised over robots and legs.

Every function returns a torque (N m) for the joints the unit acts on; which phases stimulate
it, and so its activity, is decided by the caller (:mod:`b4lc_torch.control.controller`).
Angles follow ``biped.xml``: sagittal joints turn about +y (hip_y > 0 extension, knee > 0 flexion,
ankle_y > 0 plantar-flexion); the *thigh angle* is pelvis pitch + hip_y, > 0 behind the body.
"""
from __future__ import annotations

import torch
from torch import nn

from suites.readings import OMEGA0


def pd(kp: float, kd: float, error: torch.Tensor, rate: torch.Tensor) -> torch.Tensor:
    """Proportional-derivative feedback ``kp * error - kd * rate``."""
    return kp * error - kd * rate


def lock_hip(target: torch.Tensor, thigh: torch.Tensor, thigh_rate: torch.Tensor, kp: float,
             kd: float) -> torch.Tensor:
    """Lock Hip: stops the hip flexion of the swing leg at the target thigh angle (end of swing).

    Its (mostly positive, i.e. extending) braking torque is the tau^h of fitness term f4, Eq. (9).
    """
    return pd(kp, kd, target - thigh, thigh_rate)


def foot_placement_target(theta0: float, c_d: float, c_v: float, offset: torch.Tensor,
                          velocity: torch.Tensor) -> torch.Tensor:
    """Swing-thigh target theta = theta0 + c_d d + c_v v (SIMBICON-style foot placement).

    ``offset`` is the centre of mass relative to the stance foot and ``velocity`` the CoM velocity
    along the same axis. Returned with the thigh-angle sign (forward placement is negative).
    """
    return -(theta0 + c_d * offset + c_v * velocity)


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


def xcom_correction(xcom_rel: torch.Tensor, progress: torch.Tensor, v_ref: float,
                    step_duration: float) -> torch.Tensor:
    """Xcom Correction: ΔXcom, the sagittal deviation of the extrapolated centre of mass from its
    reference, used by fitness f2 (Eq. (7)) and reward (14).

    ``xcom_rel`` is XcoM minus the supporting foot; the reference is the XcoM of a body moving
    at exactly ``v_ref`` whose CoM passes the foot at mid-stance of a ``step_duration`` step:
    ``v_ref / ω0 + v_ref * step_duration * (progress - 0.5)``.
    """
    reference = v_ref / OMEGA0 + v_ref * step_duration * (progress - 0.5)
    return xcom_rel - reference


class PICFV(nn.Module):
    """Control Forward Velocity, PI baseline: ankle torque against the forward-velocity error.

    Too fast -> plantar-flexion (positive) slows the body's pendulum motion over the stance foot,
    too slow -> dorsi-flexion. Same interface as the learned CFV (``forward(state, error,
    integral) -> [B, 2]``); the state (CoM position, CoM velocity, stance progress per leg) is
    unused here.
    """

    def __init__(self, kp: float, ki: float, max_torque: float):
        super().__init__()
        self.kp, self.ki, self.max_torque = kp, ki, max_torque

    def forward(self, state: torch.Tensor, error: torch.Tensor, integral: torch.Tensor) -> torch.Tensor:
        del state
        tau = (self.kp * error + self.ki * integral).clamp(-self.max_torque, self.max_torque)
        return tau.expand(-1, 2)
