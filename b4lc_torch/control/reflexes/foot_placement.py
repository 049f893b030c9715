"""Foot placement of the swing leg: the sagittal target of the thigh (which Active Hip Swing and
Lock Hip drive to), the lateral placement on the XcoM (Hof) and the swing hip's yaw."""
from __future__ import annotations

import torch

from b4lc_torch.control.reflexes.pd import pd
from suites.readings import HIP_Z


def foot_placement_target(theta0: float, c_d: float, c_v: float, offset: torch.Tensor,
                          velocity: torch.Tensor, max_angle=None) -> torch.Tensor:
    """Swing-thigh target theta = theta0 + c_d d + c_v v (SIMBICON-style foot placement).

    ``offset`` is the centre of mass relative to the stance foot and ``velocity`` the CoM velocity
    along the same axis. ``max_angle`` (rad, optional): theta at most this, so that a fast body
    (after a forward push) gets a foot that still reaches the ground, not one thrown far ahead
    and high, onto which the body drops. Returned with the thigh-angle sign (forward is negative).
    """
    theta = theta0 + c_d * offset + c_v * velocity
    if max_angle is not None:
        theta = torch.minimum(theta, torch.as_tensor(max_angle, dtype=theta.dtype))
    return -theta


def sagittal_target(r: dict, foot_f: torch.Tensor, s: dict, cyclic: torch.Tensor, fp: dict) -> torch.Tensor:
    """The swing thigh's target ``[B, 1]`` (:func:`foot_placement_target` from the supporting foot
    ``foot_f``). Long first steps: ``theta0`` ramps from ``start_theta0`` to its cyclic value over
    ``ramp_time`` s of cyclic walking (the short steps of fast walking would topple a slow robot);
    the CFV's placement output (state ``cfv_place``) shifts it."""
    ramp = 1.0 - cyclic * (s["mode_time"] / fp["ramp_time"]).clamp(0, 1)
    theta0 = fp["theta0"] + (fp["start_theta0"] - fp["theta0"]) * ramp + s["cfv_place"]
    return foot_placement_target(theta0, fp["c_d"], fp["c_v"], r["com_f"][:, None] - foot_f,
                                 r["vel_f"][:, None], fp.get("max_angle"))


def lateral_foot_placement(swing: torch.Tensor, xcom_lateral: torch.Tensor, side: torch.Tensor,
                           com_vel_lateral: torch.Tensor, feet_lateral: torch.Tensor,
                           feet_vel_lateral: torch.Tensor, fp: dict) -> torch.Tensor:
    """Frontal hip torque ``[B, 2]`` that puts each swing foot at XcoM + side * ``lat_offset``
    (+ ``lat_c_v`` per m/s of lateral CoM velocity), in task space (Hof's lateral foot placement)."""
    target = xcom_lateral + side * fp["lat_offset"] + fp["lat_c_v"] * com_vel_lateral
    return torch.where(swing, pd(fp["kp_lat"], fp["kd_lat"], target - feet_lateral, feet_vel_lateral),
                       torch.zeros_like(feet_lateral))


def hip_yaw(active: torch.Tensor, leg_q: torch.Tensor, leg_qd: torch.Tensor, fp: dict) -> torch.Tensor:
    """Hip yaw torque ``[B, 2]`` that turns the legs of ``active`` (swing, propulsion) straight."""
    return torch.where(active, pd(fp["kp_yaw"], fp["kd_yaw"], -leg_q[..., HIP_Z], leg_qd[..., HIP_Z]),
                       torch.zeros_like(active, dtype=leg_q.dtype))
