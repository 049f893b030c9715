"""The proportional-derivative feedback that every reflex is built from."""
from __future__ import annotations

import torch


def pd(kp: float, kd: float, error: torch.Tensor, rate: torch.Tensor) -> torch.Tensor:
    """Proportional-derivative feedback ``kp * error - kd * rate``."""
    return kp * error - kd * rate
