"""Motor patterns: feed-forward torque profiles of the paper's Eq. (1) (Section III-A).

Leg Propel (LP) pushes the ankle into plantar-flexion during *propulsion*; Active Hip Swing (AHS)
flexes the hip during *leg swing*. Their six PSO parameters (Section III-C) are

    [T_a1, T_a2, A_a, T_h1, T_h2, A_h]

with T1, T2 as fractions of the pattern's constant duration T3 and A as a fraction of the
pattern's ``max_torque`` (N m), so that the bounds of Eq. (4) read directly on them.
"""
from __future__ import annotations

import torch
from torch import nn

PARAM_NAMES = ("T_a1", "T_a2", "A_a", "T_h1", "T_h2", "A_h")


def sigmoid_pattern(t: torch.Tensor, A: torch.Tensor, T1: torch.Tensor, T2: torch.Tensor,
                    T3: torch.Tensor | float) -> torch.Tensor:
    """Eq. (1): rises as a half sine to A over [0, T1), holds A until T2, falls to 0 at T3.

    Zero before t = 0 and from T3 on. Works elementwise with broadcasting; T1 = 0 gives an
    immediate step to A, T2 = T3 a step down.
    """
    pi = torch.pi
    rise = 0.5 + 0.5 * torch.sin(pi * (t / T1.clamp_min(1e-9) - 0.5))
    fall = 0.5 - 0.5 * torch.sin(pi * ((t - T2) / (T3 - T2).clamp_min(1e-9) - 0.5))
    shape = torch.where(t < T1, rise, torch.where(t < T2, torch.ones_like(t), fall))
    return A * torch.where((t >= 0) & (t < T3), shape, torch.zeros_like(t))


class MotorPatterns(nn.Module):
    """LP (ankle) and AHS (hip) for both legs of a batch of robots.

    ``params`` is the default ``[6]`` parameter vector; ``forward`` also takes a per-robot
    ``[B, 6]`` tensor (one PSO particle per robot). Torque signs follow ``biped.xml``: LP is
    positive (plantar-flexion), AHS negative (hip flexion).
    """

    def __init__(self, params, lp_duration: float, ahs_duration: float, lp_max_torque: float,
                 ahs_max_torque: float):
        super().__init__()
        self.register_buffer("params", torch.as_tensor(params, dtype=torch.float32).reshape(6))
        self.lp_duration, self.ahs_duration = float(lp_duration), float(ahs_duration)
        self.lp_max_torque, self.ahs_max_torque = float(lp_max_torque), float(ahs_max_torque)

    def forward(self, t_lp: torch.Tensor, t_ahs: torch.Tensor,
                params: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Torques ``(lp, ahs)``, each ``[B, 2]``, from the times since each pattern started.

        A negative time means the pattern is not running (its phase is not active).
        """
        p = (self.params if params is None else params).to(t_lp.dtype)
        p = p.expand(t_lp.shape[0], 6)[:, None, :]  # [B, 1, 6], broadcast over legs
        lp = sigmoid_pattern(t_lp, p[..., 2] * self.lp_max_torque, p[..., 0] * self.lp_duration,
                             p[..., 1] * self.lp_duration, self.lp_duration)
        ahs = sigmoid_pattern(t_ahs, p[..., 5] * self.ahs_max_torque, p[..., 3] * self.ahs_duration,
                              p[..., 4] * self.ahs_duration, self.ahs_duration)
        return lp, -ahs

    def stimulated(self, propulsion: torch.Tensor, swing: torch.Tensor, phase_time: torch.Tensor,
                   leg_clock: torch.Tensor, params: torch.Tensor | None = None
                   ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(lp, ahs)`` as the walking phases stimulate them: Leg Propel from the start of
        propulsion, Active Hip Swing from lift-off through leg swing and heel strike."""
        t_lp = torch.where(propulsion, phase_time, torch.full_like(phase_time, -1.0))
        t_ahs = torch.where(swing, leg_clock, torch.full_like(leg_clock, -1.0))
        return self(t_lp, t_ahs, params)
