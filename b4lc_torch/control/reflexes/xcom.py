"""Xcom Correction: ΔXcom, the deviation of the extrapolated centre of mass from its reference."""
from __future__ import annotations

import torch

from suites.readings import OMEGA0


def xcom_correction(xcom_rel: torch.Tensor, progress: torch.Tensor, v_ref: float,
                    step_duration: float) -> torch.Tensor:
    """ΔXcom, the sagittal deviation of the extrapolated centre of mass from its reference, used
    by fitness f2 (Eq. (7)) and reward (14).

    ``xcom_rel`` is XcoM minus the supporting foot; the reference is the XcoM of a body moving
    at exactly ``v_ref`` whose CoM passes the foot at mid-stance of a ``step_duration`` step:
    ``v_ref / ω0 + v_ref * step_duration * (progress - 0.5)``.
    """
    reference = v_ref / OMEGA0 + v_ref * step_duration * (progress - 0.5)
    return xcom_rel - reference
