"""Hold control of the passive joints: abdomen and arms."""
from __future__ import annotations

import torch

from b4lc_torch.control.reflexes.pd import pd


def hold_control(rest: torch.Tensor, rate: torch.Tensor, ho: dict) -> torch.Tensor:
    """Hold control of the abdomen (3) and arm (6) joints ``[B, 9]``: PD about the posture
    ``ho["posture"]``; ``rest`` is the joint angle minus that posture."""
    return torch.cat([pd(ho["kp_abdomen"], ho["kd_abdomen"], -rest[:, :3], rate[:, :3]),
                      pd(ho["kp_arm"], ho["kd_arm"], -rest[:, 3:], rate[:, 3:])], -1)
