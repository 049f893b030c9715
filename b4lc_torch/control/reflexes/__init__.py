"""Reflexes: the feedback units of B4LC (paper Section IV-A), one module per reflex, vectorised
over robots and legs.

Every function returns a torque (N m) for the joints the unit acts on; which phases stimulate
it, and so its activity, is decided by the caller (:class:`~b4lc_torch.control.controller.B4LC`).
Angles follow ``biped.xml``: sagittal joints turn about +y (hip_y > 0 extension, knee > 0 flexion,
ankle_y > 0 plantar-flexion); the *thigh angle* is pelvis pitch + hip_y, > 0 behind the body.
"""
from b4lc_torch.control.reflexes.ankle import ankle_reflex, foot_roll, standing_balance
from b4lc_torch.control.reflexes.cfv import PICFV, HeldAction, make_cfv
from b4lc_torch.control.reflexes.foot_placement import (
    foot_placement_target, hip_yaw, lateral_foot_placement, sagittal_target)
from b4lc_torch.control.reflexes.holds import hold_control
from b4lc_torch.control.reflexes.knee import knee_reflex
from b4lc_torch.control.reflexes.lock_hip import lock_hip, swing_hip
from b4lc_torch.control.reflexes.pd import pd
from b4lc_torch.control.reflexes.posture import posture_torques, support_weights, trunk_posture
from b4lc_torch.control.reflexes.xcom import xcom_correction

__all__ = ["pd", "lock_hip", "swing_hip", "foot_placement_target", "sagittal_target", "lateral_foot_placement",
           "hip_yaw", "trunk_posture", "support_weights", "posture_torques", "knee_reflex", "ankle_reflex",
           "foot_roll", "standing_balance", "xcom_correction", "hold_control", "PICFV", "HeldAction", "make_cfv"]
