"""Control-Forward-Velocity (CFV) reflex network, Eq. (10) of the paper.

The CFV reflex at each ankle produces a compensating torque

    a(t) = theta^T Phi(s),                                               (10)

where ``Phi`` is a vector of normalised Gaussian radial basis functions over
the 3-D reflex state ``s = [x1, x2, x3]`` and ``theta`` the policy parameters
learned with EM-RL (Eqs. (11)-(14), see :mod:`b4lc_torch.objectives.emrl`).

State convention (defined by the caller, e.g. the environment):

* ``x1`` -- forward position of the CoM relative to the stance foot [m],
* ``x2`` -- forward CoM velocity [m/s],
* ``x3`` -- progress of the stance phase, in ``[0, 1]``.

Design: the state is **per leg**, ``s`` has shape ``[..., n_legs, 3]`` (each
row expressed in that leg's own stance frame) and the output has shape
``[..., n_legs]`` (one ankle torque per leg, leg order is the caller's, e.g.
``[left, right]``).  A **single parameter vector** ``theta`` of shape
``[n_features]`` is shared by both legs: the reflex is bilaterally symmetric
and the per-leg state already carries the side information, which halves the
dimension of the parameter space EM-RL has to explore.  The map stays linear
in ``theta`` (before the optional torque clamp).

Beyond the paper, ``n_outputs = 2`` adds a second output per leg from the same features:
B4LC (:mod:`b4lc_torch.control.reflexes.cfv`) adds the stance legs' value to the swing leg's
foot-placement angle, so that the reflex also acts where the step is placed, not only
through the ankle's short contact (``trainer.placement_scale`` of ``trainer=emrl``); a third
output adds swing knee flexion (foot clearance, ``trainer.clearance_scale``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn

__all__ = ["RBFBasis", "CFVNetwork", "make_cfv_module"]


def _as_tuple(x, n: int, name: str) -> tuple[float, ...]:
    if isinstance(x, (int, float)):
        return (float(x),) * n
    x = tuple(float(v) for v in x)
    if len(x) != n:
        raise ValueError(f"{name} must have {n} entries, got {len(x)}.")
    return x


def _const(like: torch.Tensor, values: Sequence[float]) -> torch.Tensor:
    """``values`` (one per output) as a tensor of ``like``'s dtype and device."""
    return torch.tensor(values, dtype=like.dtype, device=like.device)


class RBFBasis(nn.Module):
    """Normalised Gaussian radial basis functions ``Phi(s)`` of Eq. (10).

    Centres lie on a regular grid: ``centers_per_dim[d]`` points evenly spaced
    over ``[low[d], high[d]]`` for every state dimension ``d`` (Cartesian
    product, ``n_features = prod(centers_per_dim)``, C-order: the last
    dimension varies fastest).  The Gaussian width along ``d`` is
    ``width_factor * spacing[d]`` with ``spacing[d] = (high-low)/(n-1)``
    (``high - low`` when a dimension has a single centre).

    The features are normalised so that ``Phi(s).sum(-1) == 1``; this is
    computed as a softmax of the Gaussian log-activations (max-subtracted),
    so it is finite even far outside the grid, where the nearest centre wins.

    Centres and widths are buffers (not learnable).

    Args:
        centers_per_dim: number of centres per state dimension.
        low, high: grid range per dimension (scalars are broadcast).
        width_factor: Gaussian std as a multiple of the grid spacing.
    """

    centers: torch.Tensor
    widths: torch.Tensor

    def __init__(
        self,
        centers_per_dim: Sequence[int] = (5, 5, 3),
        low: Sequence[float] | float = (-0.3, 0.0, 0.0),
        high: Sequence[float] | float = (0.3, 2.0, 1.0),
        width_factor: float = 1.0,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        super().__init__()
        counts = tuple(int(n) for n in centers_per_dim)
        if not counts or any(n < 1 for n in counts):
            raise ValueError(f"centers_per_dim must be positive ints, got {centers_per_dim}.")
        d = len(counts)
        lo = _as_tuple(low, d, "low")
        hi = _as_tuple(high, d, "high")
        if any(h <= l for l, h in zip(lo, hi)):
            raise ValueError(f"need high > low in every dimension, got low={lo}, high={hi}.")
        if not width_factor > 0:
            raise ValueError(f"width_factor must be > 0, got {width_factor}.")
        axes = [torch.linspace(l, h, n, dtype=torch.float64) for l, h, n in zip(lo, hi, counts)]
        grid = torch.meshgrid(*axes, indexing="ij")
        centers = torch.stack([g.reshape(-1) for g in grid], dim=-1)  # [F, D]
        spacing = torch.tensor(
            [(h - l) / (n - 1) if n > 1 else (h - l) for l, h, n in zip(lo, hi, counts)],
            dtype=torch.float64,
        )
        self.centers_per_dim = counts
        self.low, self.high, self.width_factor = lo, hi, float(width_factor)
        self.register_buffer("centers", centers.to(dtype))
        self.register_buffer("widths", (width_factor * spacing).to(dtype))

    @property
    def state_dim(self) -> int:
        return len(self.centers_per_dim)

    @property
    def n_features(self) -> int:
        return self.centers.shape[0]

    def log_activations(self, s: torch.Tensor) -> torch.Tensor:
        """Un-normalised Gaussian log-activations, shape ``[..., n_features]``."""
        if s.shape[-1] != self.state_dim:
            raise ValueError(f"state must end with dim {self.state_dim}, got shape {tuple(s.shape)}.")
        z = (s.unsqueeze(-2).to(self.centers.dtype) - self.centers) / self.widths  # [..., F, D]
        return -0.5 * z.pow(2).sum(-1)

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        """``Phi(s)`` of shape ``[..., n_features]``, summing to 1 over the last dim."""
        return torch.softmax(self.log_activations(s), dim=-1)

    def extra_repr(self) -> str:
        return (
            f"centers_per_dim={self.centers_per_dim}, low={self.low}, high={self.high}, "
            f"width_factor={self.width_factor}"
        )


class CFVNetwork(nn.Module):
    """CFV reflex policy ``a = output_scale * theta^T Phi(s)``, Eq. (10).

    ``theta`` is an ``nn.Parameter`` of shape ``[n_params]`` shared by all legs; the input state
    is per leg, ``[..., n_legs, state_dim]`` and the output ``[..., n_legs]`` (the paper's ankle
    torque in N*m, ``n_outputs = 1``) or ``[..., n_legs, n_outputs]``: with ``n_outputs > 1``
    ``theta`` holds one block of ``n_features`` weights per output (``n_params = n_outputs *
    n_features``, output-major), each output its own linear map of the same features (see the
    module docstring; B4LC reads a second output as a swing foot-placement offset).

    Args:
        basis: the feature map; a default :class:`RBFBasis` if ``None``.
        n_legs: number of legs (rows of the state), 2 for the biped.
        output_scale: output per unit of ``theta^T Phi`` [N*m], one value or one per output.
        max_torque: if given, outputs are clamped to ``[-max_torque, max_torque]`` (one value
            or one per output).
        init_std: std of the random initial ``theta`` (0 -> zeros).
        seed: seed for the random initialisation (own generator).
        n_outputs: outputs per leg (1: the paper's ankle torque).
    """

    def __init__(
        self,
        basis: RBFBasis | None = None,
        *,
        n_legs: int = 2,
        output_scale: float | Sequence[float] = 1.0,
        max_torque: float | Sequence[float] | None = None,
        init_std: float = 0.0,
        seed: int | None = None,
        n_outputs: int = 1,
    ) -> None:
        super().__init__()
        self.basis = basis if basis is not None else RBFBasis()
        self.n_legs = int(n_legs)
        if int(n_outputs) < 1:
            raise ValueError(f"n_outputs must be >= 1, got {n_outputs}.")
        self.n_outputs = int(n_outputs)
        scale = _as_tuple(output_scale, self.n_outputs, "output_scale")
        self.output_scale = scale[0] if self.n_outputs == 1 else scale
        if max_torque is not None:
            limits = _as_tuple(max_torque, self.n_outputs, "max_torque")
            if not all(m > 0 for m in limits):
                raise ValueError(f"max_torque must be > 0 or None, got {max_torque}.")
            max_torque = limits[0] if self.n_outputs == 1 else limits
        self.max_torque = max_torque
        theta = torch.zeros(self.n_outputs * self.basis.n_features, dtype=self.basis.centers.dtype)
        if init_std > 0:
            g = torch.Generator().manual_seed(0 if seed is None else int(seed))
            theta = init_std * torch.randn(theta.shape, generator=g, dtype=theta.dtype)
        self.theta = nn.Parameter(theta)

    @property
    def n_features(self) -> int:
        return self.basis.n_features

    @property
    def n_params(self) -> int:
        """Length of ``theta``: ``n_outputs * n_features``."""
        return self.n_outputs * self.n_features

    def features(self, s: torch.Tensor) -> torch.Tensor:
        """``Phi(s)``: ``[..., n_legs, state_dim] -> [..., n_legs, n_features]``."""
        if s.ndim < 2 or s.shape[-2] != self.n_legs:
            raise ValueError(
                f"state must have shape [..., {self.n_legs}, {self.basis.state_dim}], got {tuple(s.shape)}."
            )
        return self.basis(s)

    def forward(
        self, s: torch.Tensor, theta: torch.Tensor | None = None, *, clamp: bool = True
    ) -> torch.Tensor:
        """Outputs ``[..., n_legs]`` (``[..., n_legs, n_outputs]`` if ``n_outputs > 1``) for
        states ``s`` of shape ``[..., n_legs, 3]``.

        Args:
            s: per-leg reflex state.
            theta: ``None`` (use ``self.theta``), a vector ``[n_params]``
                (broadcast over all of ``s``), or a batch ``[*B, n_params]``
                of parameter vectors whose batch dims ``B`` are a leading
                prefix of ``s.shape[:-2]`` -- e.g. ``theta[K, P]`` with
                ``s[K, 2, 3]`` or ``s[K, T, 2, 3]`` evaluates K different
                policies (K exploratory episodes in one batched env) in one call.
            clamp: apply the ``max_torque`` clamp (the map is linear in
                ``theta`` only before clamping).
        """
        phi = self.features(s)  # [..., n_legs, F]
        if theta is None:
            theta = self.theta
        if theta.shape[-1] != self.n_params:
            raise ValueError(f"theta must end with dim {self.n_params}, got {tuple(theta.shape)}.")
        tb = theta.shape[:-1]
        sb = phi.shape[:-2]
        if len(tb) > len(sb) or tuple(sb[: len(tb)]) != tuple(tb):
            raise ValueError(
                f"theta batch dims {tuple(tb)} must be a leading prefix of the state batch dims {tuple(sb)}."
            )
        # One block of weights per output: [*B, 1.., 1 (legs), O, F] against phi [..., legs, 1, F].
        theta = theta.reshape(tuple(tb) + (1,) * (phi.ndim - 1 - len(tb)) + (self.n_outputs, self.n_features))
        a = (phi.unsqueeze(-2) * theta.to(phi.dtype)).sum(-1)  # [..., n_legs, n_outputs]
        scale = _as_tuple(self.output_scale, self.n_outputs, "output_scale")
        if any(v != 1.0 for v in scale):
            a = a * _const(phi, scale)
        if clamp and self.max_torque is not None:
            limit = _const(phi, _as_tuple(self.max_torque, self.n_outputs, "max_torque"))
            a = torch.maximum(torch.minimum(a, limit), -limit)
        return a[..., 0] if self.n_outputs == 1 else a

    def extra_repr(self) -> str:
        return (
            f"n_features={self.n_features}, n_legs={self.n_legs}, n_outputs={self.n_outputs}, "
            f"output_scale={self.output_scale}, max_torque={self.max_torque}"
        )


def make_cfv_module(
    net: CFVNetwork,
    in_key: NestedKey = ("cfv", "state"),
    out_key: NestedKey = ("cfv", "action"),
    theta_key: NestedKey | None = ("cfv", "theta"),
) -> TensorDictModule:
    """Wrap ``net`` as a :class:`~tensordict.nn.TensorDictModule`.

    Reads the per-leg state at ``in_key`` and, when present, a per-env
    parameter vector at ``theta_key`` (shape ``[*batch, n_params]``, e.g.
    one exploratory ``theta_k`` per env of a batched env); when that entry is
    absent (or ``theta_key is None``) the network's own ``theta`` is used.
    Writes the outputs (ankle torques) ``[*batch, n_legs(, n_outputs)]`` at ``out_key``.
    """
    in_keys = [in_key] if theta_key is None else [in_key, theta_key]
    # strict=False: a missing theta entry is passed as None -> net.theta.
    return TensorDictModule(net, in_keys=in_keys, out_keys=[out_key], strict=False)
