"""The CFV reflex of Eq. (10) as a Gaussian TorchRL policy, for stock objectives (PPO, A2C...).

:func:`make_cfv_actor` puts a :class:`~b4lc_torch.modules.CFVNetwork` into a
:class:`~torchrl.modules.ProbabilisticActor` over the reflex env
(:func:`~b4lc_torch.envs.make_reflex_env`)::

    a ~ N(theta^T Phi(s), sigma^2 I),    one a per ankle, s the leg's CFV state,

with the mean the deterministic CFV itself (the network's output, clamped to its
``max_torque``), so the network after training is what ``B4LC(config, cfv=CFVSlot(net))`` and
``scripts/evaluate.py checkpoint=`` run. The exploration ``sigma`` (N m) is one learned
parameter for both ankles, bounded: :class:`BoundedScale`.
"""
from __future__ import annotations

import math

import torch
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import TensorSpec
from torchrl.modules import IndependentNormal, ProbabilisticActor

from b4lc_torch.modules.cfv import CFVNetwork

__all__ = ["BoundedScale", "make_cfv_actor"]


class BoundedScale(nn.Module):
    """``loc -> (loc, sigma)`` with ``sigma = sigma_min + (sigma_max - sigma_min) sigmoid(rho)``,
    ``rho`` a learned scalar started at ``sigma_init``; ``sigma_min == sigma_max`` fixes it."""

    def __init__(self, sigma_init: float, sigma_min: float, sigma_max: float):
        super().__init__()
        if not 0 < sigma_min <= sigma_init <= sigma_max:
            raise ValueError(f"need 0 < sigma_min <= sigma_init <= sigma_max, got "
                             f"{sigma_min}, {sigma_init}, {sigma_max}")
        if sigma_min < sigma_max and not sigma_min < sigma_init < sigma_max:
            raise ValueError(f"sigma_init={sigma_init} must lie strictly inside ({sigma_min}, {sigma_max})")
        self.sigma_min, self.sigma_max = float(sigma_min), float(sigma_max)
        u = 0.5 if sigma_min == sigma_max else (sigma_init - sigma_min) / (sigma_max - sigma_min)
        self.rho = nn.Parameter(torch.tensor(math.log(u / (1 - u))))

    @property
    def sigma(self) -> torch.Tensor:
        return self.sigma_min + (self.sigma_max - self.sigma_min) * torch.sigmoid(self.rho)

    def forward(self, loc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return loc, self.sigma.to(loc.dtype).expand_as(loc)

    def extra_repr(self) -> str:
        return f"sigma in [{self.sigma_min}, {self.sigma_max}]"


def make_cfv_actor(net: CFVNetwork, *, sigma_init: float, sigma_min: float, sigma_max: float,
                   spec: TensorSpec | None = None, in_key: NestedKey = "cfv_state") -> ProbabilisticActor:
    """A ``ProbabilisticActor`` reading the per-leg CFV state ``in_key`` ``[*B, 2, 3]`` and writing
    ``"loc"``, ``"scale"``, ``"action"`` ``[*B, 2]`` and its ``"action_log_prob"`` (the two ankles
    one event); the mean ``"loc"`` is ``net(state)``. ``spec``: the env's action spec."""
    module = TensorDictModule(nn.Sequential(net, BoundedScale(sigma_init, sigma_min, sigma_max)),
                              in_keys=[in_key], out_keys=["loc", "scale"])
    return ProbabilisticActor(module, in_keys=["loc", "scale"], spec=spec, distribution_class=IndependentNormal,
                              return_log_prob=True)
