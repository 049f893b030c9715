"""Control Forward Velocity (CFV, paper Sec. IV-B/C): everything of the reflex in one place.

The CFV *slot* of B4LC is any module ``(state [B, 2, 3], error [B, 1], integral [B, 1]) -> [B, 2]``
ankle torques (or ``[B, 2, n]`` with further swing-leg outputs, :func:`split_outputs`):

* :class:`PICFV`: the PI reflex on the forward-velocity error, the pre-learning baseline;
* :class:`CFVSlot`: a learned network ``a = theta^T Phi(s)`` of Eq. (10)
  (:class:`~b4lc_torch.modules.cfv.CFVNetwork`), one parameter vector per robot while EM-RL
  explores; :func:`load_cfv_checkpoint` rebuilds it from an EM-RL or PPO checkpoint;
* :class:`HeldAction`: the action of the reflex env (:class:`~b4lc_torch.envs.reflex.ReflexEnv`).

:func:`make_cfv` builds a slot from a preset's ``cfv`` section; :func:`control_forward_velocity`
is the unit of one control step: the state ``s`` of Eq. (10), a new action every
``cfv.update_period`` (25 ms), held in between, and the ankle torques of the legs on the ground.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from b4lc_torch.checkpoints import CheckpointError, load_checkpoint
from b4lc_torch.modules.cfv import CFVNetwork, RBFBasis

#: The controller state the slot's outputs are held in: ankle torques, then the swing leg's
#: foot-placement offset and extra knee flexion (rad).
HELD = ("cfv_hold", "cfv_place", "cfv_clear")
#: Trainer checkpoints that hold a learned CFV reflex.
CFV_KINDS = ("emrl", "ppo")
_LAYOUT_KEYS = ("theta", "centers_per_dim", "low", "high", "width_factor", "n_legs", "output_scale",
                "max_torque")


class PICFV(nn.Module):
    """Control Forward Velocity, PI baseline: ankle torque against the forward-velocity error.

    Too fast -> plantar-flexion (positive) slows the body's pendulum motion over the stance foot,
    too slow -> dorsi-flexion. The torque is at most ``max_torque`` N m either way; ``max_brake``
    (default ``max_torque``) caps the plantar-flexion alone: 0 gives a reflex that only speeds a
    slow body up. Same interface as the learned CFV (``forward(state, error, integral) -> [B, 2]``);
    the state (CoM position, CoM velocity, stance progress per leg) is unused here.
    """

    def __init__(self, kp: float, ki: float, max_torque: float, max_brake: float | None = None):
        super().__init__()
        self.kp, self.ki, self.max_torque = kp, ki, max_torque
        self.max_brake = max_torque if max_brake is None else max_brake

    def forward(self, state: Tensor, error: Tensor, integral: Tensor) -> Tensor:
        del state
        tau = torch.maximum(self.kp * error + self.ki * integral, -torch.as_tensor(self.max_torque))
        return torch.minimum(tau, torch.as_tensor(self.max_brake)).expand(-1, 2)


class CFVSlot(nn.Module):
    """Adapter from a :class:`CFVNetwork` to the B4LC ``cfv`` slot.

    The learned reflex of Eq. (10) uses the per-leg state only (``error`` and ``integral``, the
    PI baseline's inputs, are ignored). :attr:`episode_theta` selects the parameters: ``None``
    uses the network's own (mean) ``theta``; a ``[B, n_params]`` tensor gives robot ``b`` of the
    batched env its own ``theta_b`` (K exploratory EM-RL episodes side by side in one env).
    """

    def __init__(self, net: CFVNetwork):
        super().__init__()
        self.net = net
        self.episode_theta: Tensor | None = None

    @property
    def n_params(self) -> int:
        return self.net.n_params

    def set_episode_theta(self, theta: Tensor | None) -> None:
        """Per-robot parameters ``[B, n_params]`` for the next episodes, or ``None``."""
        if theta is not None:
            theta = torch.as_tensor(theta).detach()
            if theta.ndim != 2 or theta.shape[1] != self.n_params:
                raise ValueError(f"episode theta must have shape [B, {self.n_params}], "
                                 f"got {tuple(theta.shape)}")
        self.episode_theta = theta

    def forward(self, state: Tensor, error: Tensor, integral: Tensor) -> Tensor:
        theta = self.episode_theta
        if theta is not None and theta.shape[0] != state.shape[0]:
            raise ValueError(f"episode theta holds {theta.shape[0]} robots, the state {state.shape[0]}")
        return self.net(state, theta)

    def extra_repr(self) -> str:
        per_robot = None if self.episode_theta is None else tuple(self.episode_theta.shape)
        return f"episode_theta={per_robot}"


class HeldAction(nn.Module):
    """The CFV slot of the reflex env's controller: returns the action of the robots' last
    decision (buffer ``action`` [N, 2]) and keeps the CFV state it was last called with
    (buffer ``state`` [N, 2, 3])."""

    def __init__(self, num_envs: int):
        super().__init__()
        self.register_buffer("action", torch.zeros(num_envs, 2))
        self.register_buffer("state", torch.zeros(num_envs, 2, 3))

    def forward(self, state: Tensor, error: Tensor, integral: Tensor) -> Tensor:
        self.state.copy_(state)
        return self.action


def split_outputs(out: Tensor, lead: Tensor, cyclic: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """The slot's output as the values of :data:`HELD`: ankle torques ``[B, 2]``, the swing
    foot-placement offset ``[B, 1]`` (rad, added to ``theta0``) and the swing knee's extra flexion
    ``[B, 1]`` (rad, added to ``knee.swing_angle``). A slot with 2 or 3 outputs per leg,
    ``[B, 2, n]``, sets the swing values it has from the supporting legs' (``lead``) values, in
    cyclic walking only; an ankle-only slot (``[B, 2]``, the paper) leaves the swing leg alone."""
    swing = out.new_zeros(out.shape[0], len(HELD) - 1)
    if out.dim() == 2:
        return out, swing[:, :1], swing[:, 1:]
    n = out.shape[-1] - 1
    if n > swing.shape[1]:
        raise ValueError(f"CFV slot: {out.shape[-1]} outputs per leg, at most {len(HELD)} are known {HELD}")
    swing[:, :n] = (lead[..., None] * out[..., 1:]).sum(1) * cyclic  # [B, outputs - 1]
    return out[..., 0], swing[:, :1], swing[:, 1:]


def control_forward_velocity(slot: nn.Module | None, s: dict, r: dict, g: dict, lead: Tensor, *,
                             v_ref: float, step_duration: float, period: float, dt: float) -> dict:
    """One control step of CFV. ``s`` the controller state, ``r`` the readings, ``g`` the SPG's
    output. Returns the CFV state ``s`` of Eq. (10) per leg (``state`` [B, 2, 3]: CoM relative to
    the foot, CoM velocity, stance progress; ``progress`` [B, 2] alone), the next
    ``cfv_integral``, ``cfv_clock`` and held outputs (:data:`HELD`), and ``ground_share`` [B, 2]:
    the legs on the ground that share the ankle torque (``tau``, cyclic walking only)."""
    progress = (g["leg_clock"] / step_duration).clamp(0, 1) * (~g["swing"])
    state = torch.stack([r["com_f"][:, None] - r["feet_f"], r["vel_f"][:, None].expand(-1, 2), progress], -1)
    error = r["vel_f"][:, None] - v_ref
    cyclic = g["cyclic"] > 0
    integral = torch.where(cyclic, (s["cfv_integral"] + error * dt).clamp(-1, 1), s["cfv_integral"])
    clock = s["cfv_clock"] + dt
    if slot is None:
        held = {k: torch.zeros_like(s[k]) for k in HELD}
    else:
        due = clock >= period - 1e-6
        new = split_outputs(slot(state, error, integral), lead, g["cyclic"])
        held = {k: torch.where(due, v, s[k]) for k, v in zip(HELD, new)}
        clock = torch.where(due, torch.zeros_like(clock), clock)
    on_ground = (r["contact"] | g["stance"] | g["pr"]).float() * g["walking"]
    ground_share = on_ground / on_ground.sum(-1, keepdim=True).clamp_min(1)
    return {"state": state, "progress": progress, "cfv_integral": integral, "cfv_clock": clock, **held,
            "ground_share": ground_share, "tau": held["cfv_hold"] * ground_share * g["cyclic"]}


def make_cfv(config: dict, kind: str | None = None) -> nn.Module | None:
    """The CFV slot module: ``"pi"`` (baseline), ``"off"``, or a learned CFV checkpoint path (.pt)."""
    kind = config["cfv"]["kind"] if kind is None else kind
    kind = "off" if kind is False else str(kind)  # YAML 1.1 reads an unquoted off as false
    if kind == "off":
        return None
    if kind == "pi":
        c = config["cfv"]
        return PICFV(c["kp"], c["ki"], c["max_torque"], c.get("max_brake"))
    if kind.endswith(".pt"):
        return load_cfv_checkpoint(kind)
    raise ValueError(f"cfv {kind!r}: expected 'pi', 'off' or the path of a learned CFV checkpoint (.pt)")


def cfv_layout(net: CFVNetwork) -> dict[str, Any]:
    """Everything needed to rebuild ``net`` (plain values) plus its current ``theta``."""
    b = net.basis
    return {"theta": net.theta.detach().cpu().clone(), "centers_per_dim": list(b.centers_per_dim),
            "low": list(b.low), "high": list(b.high), "width_factor": float(b.width_factor),
            "n_legs": int(net.n_legs), "n_outputs": int(net.n_outputs),
            "output_scale": _plain(net.output_scale), "max_torque": _plain(net.max_torque)}


def _plain(value: float | tuple[float, ...] | None) -> float | list[float] | None:
    """A per-output setting as a float (one output), a list (several) or None."""
    return None if value is None else (float(value) if isinstance(value, (int, float)) else list(value))


def cfv_from_layout(layout: Mapping[str, Any], where: str = "cfv") -> CFVSlot:
    """Rebuild the :class:`CFVSlot` of a :func:`cfv_layout` dict (raises CheckpointError)."""
    if not isinstance(layout, Mapping):
        raise CheckpointError(f"{where}: expected a CFV layout dict, got {type(layout).__name__}")
    missing = [k for k in _LAYOUT_KEYS if k not in layout]
    if missing:
        raise CheckpointError(f"{where}: CFV layout lacks {missing}")
    try:
        basis = RBFBasis(layout["centers_per_dim"], layout["low"], layout["high"],
                         float(layout["width_factor"]))
        # Checkpoints written before the second output have no "n_outputs": the ankle alone.
        net = CFVNetwork(basis, n_legs=int(layout["n_legs"]), n_outputs=int(layout.get("n_outputs", 1)),
                         output_scale=layout["output_scale"], max_torque=layout["max_torque"])
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"{where}: invalid CFV layout ({err})") from None
    theta = layout["theta"]
    if not isinstance(theta, Tensor) or tuple(theta.shape) != (net.n_params,):
        shape = tuple(theta.shape) if isinstance(theta, Tensor) else type(theta).__name__
        raise CheckpointError(f"{where}: theta has shape {shape}, the RBF grid "
                              f"{list(layout['centers_per_dim'])} with {net.n_outputs} output(s) "
                              f"needs ({net.n_params},)")
    if not bool(torch.isfinite(theta).all()):
        raise CheckpointError(f"{where}: theta holds non-finite values")
    with torch.no_grad():
        net.theta.copy_(theta.to(net.theta.dtype))
    return CFVSlot(net)


def load_cfv_checkpoint(path: str | Path) -> CFVSlot:
    """The learned CFV reflex of an EM-RL or PPO checkpoint, ready for the controller's ``cfv`` slot.

    ``path`` is an EM-RL or PPO trainer checkpoint (``<run_dir>/checkpoint.pt`` of
    ``scripts/train.py trainer=emrl`` or ``trainer=ppo``; PPO's mean policy). Returns a
    :class:`CFVSlot` in eval mode holding the mean policy parameters ``theta``, e.g.
    ``B4LC(load_config(preset), cfv=load_cfv_checkpoint(path))``.

    Raises :class:`CheckpointError` (one line) for a missing or corrupted file, a checkpoint of
    another trainer (e.g. PSO), or a CFV entry of another layout.
    """
    ck = load_checkpoint(path, kind=CFV_KINDS)
    if "cfv" not in ck:
        raise CheckpointError(f"{path}: {ck['kind']} checkpoint without a 'cfv' entry")
    slot = cfv_from_layout(ck["cfv"], where=f"{path}: cfv")
    slot.eval()
    return slot
