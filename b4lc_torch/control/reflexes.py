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


# -- swing leg ------------------------------------------------------------------------------------

def swing_hip(leg_swing: torch.Tensor, heel_strike: torch.Tensor, tau_ahs: torch.Tensor,
              swing_target: torch.Tensor, thigh: torch.Tensor, thigh_rate: torch.Tensor,
              fp: dict, phase_time: torch.Tensor | None = None,
              clearance: torch.Tensor | float = 0.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Sagittal hip torque of the swing leg ``[B, 2]`` and the Lock Hip part of it.

    In leg swing Active Hip Swing (``tau_ahs``) drives the thigh and a soft pull (``kp_swing``,
    ``kd_swing``) guides it towards the target, flexed at least to ``clearance_angle`` +
    ``clearance`` (foot clearance at any speed; ``clearance`` (rad) is the learned CFV's fourth
    output, thigh flexion over rough ground); in heel strike Lock Hip holds it at the placement
    target, or, with ``retraction`` set, draws the target back by that many rad/s of
    ``phase_time`` in heel strike (late-swing leg retraction: a foot that meets the ground late
    lands nearer the body).
    """
    lock_target = swing_target
    if fp.get("retraction") is not None:
        lock_target = swing_target + fp["retraction"] * phase_time
    tau_lh = torch.where(heel_strike, lock_hip(lock_target, thigh, thigh_rate, fp["kp"], fp["kd"]),
                         torch.zeros_like(thigh))
    flexed = torch.minimum(swing_target, -(fp["clearance_angle"] + torch.as_tensor(clearance)))
    guide = pd(fp["kp_swing"], fp["kd_swing"], flexed - thigh, thigh_rate)
    hip_y = torch.where(leg_swing, tau_ahs + guide, tau_lh)
    return torch.where(leg_swing | heel_strike, hip_y, torch.zeros_like(thigh)), tau_lh


def lateral_foot_placement(swing: torch.Tensor, xcom_lateral: torch.Tensor, side: torch.Tensor,
                           com_vel_lateral: torch.Tensor, feet_lateral: torch.Tensor,
                           feet_vel_lateral: torch.Tensor, fp: dict) -> torch.Tensor:
    """Frontal hip torque ``[B, 2]`` that puts each swing foot at XcoM + side * ``lat_offset``
    (+ ``lat_c_v`` per m/s of lateral CoM velocity), in task space (Hof's lateral foot placement)."""
    target = xcom_lateral + side * fp["lat_offset"] + fp["lat_c_v"] * com_vel_lateral
    return torch.where(swing, pd(fp["kp_lat"], fp["kd_lat"], target - feet_lateral, feet_vel_lateral),
                       torch.zeros_like(feet_lateral))


# -- knee -----------------------------------------------------------------------------------------

def knee_reflex(weight_acceptance: torch.Tensor, propulsion: torch.Tensor, leg_swing: torch.Tensor,
                heel_strike: torch.Tensor, leg_clock: torch.Tensor, thigh: torch.Tensor,
                swing_target: torch.Tensor, knee: torch.Tensor, knee_rate: torch.Tensor,
                kn: dict, ground: torch.Tensor | float = 0.0,
                clearance: torch.Tensor | float = 0.0) -> torch.Tensor:
    """Knee torque ``[B, 2]``: yielding in weight acceptance, locking in stabilization, released in
    propulsion; in leg swing flexed to ``swing_angle`` for foot clearance, then extended to
    ``landing_angle`` (from ``extend_after`` s after lift-off over ``extend_ramp`` s, and with the
    thigh from ``extend_thigh`` on, if set), held there in heel strike.

    The extension must be done by the time the thigh reaches its target, or the foot lands under
    the body. With ``c_ground`` set the swing flexion grows by that many rad per rad of incline
    (``ground``, the ground's world pitch), up or down: uphill the ground rises under the swinging
    foot, downhill the stance leg lowers the hip. ``clearance`` (rad) is added to the swing flexion
    as well: the learned CFV's third output (foot clearance over rough ground).
    """
    swing = leg_swing | heel_strike
    ramp = ((leg_clock - kn["extend_after"]) / kn["extend_ramp"]).clamp(0, 1)
    kp_swing, kd_swing = kn["kp_swing"], kn["kd_swing"]
    if kn.get("extend_thigh") is not None:
        # In a walk the knee straightens in step with the thigh's forward swing, fully at its
        # target, so that the shank swings out ahead of the body; the extension gains take over
        # as it does (the thigh's swing would otherwise flex a soft knee further).
        span = (kn["extend_thigh"] - swing_target).clamp_min(0.05)
        ramp = torch.maximum(ramp, ((kn["extend_thigh"] - thigh) / span).clamp(0, 1))
        kp_swing = kp_swing + (kn["kp_extend"] - kp_swing) * ramp
        kd_swing = kd_swing + (kn["kd_extend"] - kd_swing) * ramp
    swing_angle = kn["swing_angle"] + clearance
    if kn.get("c_ground") is not None:
        swing_angle = swing_angle + kn["c_ground"] * torch.as_tensor(ground).abs()
    swing_knee = swing_angle + (kn["landing_angle"] - swing_angle) * torch.where(leg_swing, ramp, 1.0)
    stance_knee = torch.where(weight_acceptance, kn["acceptance_angle"], kn["stance_angle"])
    target = torch.where(swing, swing_knee, torch.where(propulsion, kn["propel_angle"], stance_knee))
    kp = torch.where(leg_swing, kp_swing, torch.where(heel_strike, kn["kp_extend"], torch.where(
        propulsion, kn["kp_propel"], kn["kp_stance"])))
    kd = torch.where(leg_swing, kd_swing, torch.where(heel_strike, kn["kd_extend"], kn["kd_stance"]))
    return kp * (target - knee) - kd * knee_rate


# -- ankle ----------------------------------------------------------------------------------------

def ankle_reflex(swing: torch.Tensor, stabilization: torch.Tensor, propulsion: torch.Tensor,
                 foot_pitch: torch.Tensor, foot_rate: torch.Tensor, ankle: torch.Tensor,
                 ankle_rate: torch.Tensor, ground: torch.Tensor | float, an: dict) -> torch.Tensor:
    """Sagittal ankle torque ``[B, 2]``: the swing foot held at ``swing_foot_pitch`` to the ground
    (world pitch about +y: > 0 toe down, < 0 toe up for a heel strike), the stance ankle compliant
    about a reference angle on that ground (``ground``, its world pitch: 0 on flat ground, < 0
    uphill; the centre of pressure rolls from heel to toe as the shank rotates over the foot).

    The reference is the angle that keeps the shank upright (0) in weight acceptance and, unless
    set otherwise, through the rest of stance. Optional per phase, as in human gait: in
    stabilization ``stance_angle`` (< 0, dorsi-flexed: the shank rotates freely over the foot up
    to it, then the plantar-flexors load up, the second rocker), in propulsion ``propel_angle``
    (> 0, plantar-flexed) with stiffness ``kp_propel``, so that the spring pushes with Leg Propel
    instead of holding the foot flat against it."""
    swing_ankle = pd(an["kp_swing"], an["kd_swing"], an["swing_foot_pitch"] + ground - foot_pitch, foot_rate)
    reference = torch.where(propulsion, an.get("propel_angle", 0.0),
                            torch.where(stabilization, an.get("stance_angle", 0.0), 0.0))
    kp = torch.where(propulsion, an.get("kp_propel", an["kp_stance"]), an["kp_stance"])
    stance_ankle = pd(kp, an["kd_stance"], ground + reference - ankle, ankle_rate)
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


# -- passive joints -------------------------------------------------------------------------------

def hold_control(rest: torch.Tensor, rate: torch.Tensor, ho: dict) -> torch.Tensor:
    """Hold control of the abdomen (3) and arm (6) joints ``[B, 9]``: PD about the posture
    ``ho["posture"]``; ``rest`` is the joint angle minus that posture."""
    return torch.cat([pd(ho["kp_abdomen"], ho["kd_abdomen"], -rest[:, :3], rate[:, :3]),
                      pd(ho["kp_arm"], ho["kd_arm"], -rest[:, 3:], rate[:, 3:])], -1)
