"""The knee reflex through the five walking phases."""
from __future__ import annotations

import torch


def knee_reflex(weight_acceptance: torch.Tensor, propulsion: torch.Tensor, leg_swing: torch.Tensor,
                heel_strike: torch.Tensor, leg_clock: torch.Tensor, knee: torch.Tensor, knee_rate: torch.Tensor,
                kn: dict, ground: torch.Tensor | float = 0.0,
                clearance: torch.Tensor | float = 0.0) -> torch.Tensor:
    """Knee torque ``[B, 2]``: yielding in weight acceptance, locking in stabilization, released in
    propulsion; in leg swing flexed to ``swing_angle`` for foot clearance, then extended to
    ``landing_angle`` (from ``extend_after`` s after lift-off over ``extend_ramp`` s), held there
    in heel strike.

    The extension must be done by the time the thigh reaches its target, or the foot lands under
    the body. With ``c_ground`` set the swing flexion grows by that many rad per rad of incline
    (``ground``, the ground's world pitch), up or down: uphill the ground rises under the swinging
    foot, downhill the stance leg lowers the hip. ``clearance`` (rad) is added to the swing flexion
    as well: the learned CFV's third output (foot clearance over rough ground).
    """
    swing = leg_swing | heel_strike
    ramp = ((leg_clock - kn["extend_after"]) / kn["extend_ramp"]).clamp(0, 1)
    swing_angle = kn["swing_angle"] + clearance
    if kn.get("c_ground") is not None:
        swing_angle = swing_angle + kn["c_ground"] * torch.as_tensor(ground).abs()
    swing_knee = swing_angle + (kn["landing_angle"] - swing_angle) * torch.where(leg_swing, ramp, 1.0)
    stance_knee = torch.where(weight_acceptance, kn["acceptance_angle"], kn["stance_angle"])
    target = torch.where(swing, swing_knee, torch.where(propulsion, kn["propel_angle"], stance_knee))
    kp = torch.where(leg_swing, kn["kp_swing"], torch.where(heel_strike, kn["kp_extend"], torch.where(
        propulsion, kn["kp_propel"], kn["kp_stance"])))
    kd = torch.where(leg_swing, kn["kd_swing"], torch.where(heel_strike, kn["kd_extend"], kn["kd_stance"]))
    return kp * (target - knee) - kd * knee_rate
