"""Trainer checkpoints and the learned-CFV loader.

A trainer checkpoint is **one file** written with ``torch.save`` that holds only tensors and
plain Python values (``dict``/``list``/``tuple``/``str``/``int``/``float``/``bool``/``None``),
so plain ``torch.load(path)`` (default ``weights_only=True``) reads it. It is written
atomically: to a temporary file in the same folder, flushed and fsync'ed, then moved over the
old one with :func:`os.replace` -- an interrupted save never leaves a half-written checkpoint.

Layout (every trainer)::

    {"format": "b4lc_torch.trainer_checkpoint", "version": 1,
     "kind": "pso" | "emrl" | "ppo",            # the trainer
     "config": {...},                           # the run's resolved config
     "iteration": int,                          # completed iterations / updates
     ...}                                       # trainer state (see b4lc_torch.trainers)

EM-RL and PPO checkpoints also carry ``"cfv"``: the CFV network's layout (RBF grid, scales)
and its current mean parameters ``theta``, from which :func:`load_cfv_checkpoint` rebuilds the
module for the controller's ``cfv`` slot. This module imports only :mod:`torch` and
:mod:`b4lc_torch.modules.cfv`, so :mod:`b4lc_torch.control.presets` can import it freely.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from b4lc_torch.modules.cfv import CFVNetwork, RBFBasis

__all__ = ["FORMAT", "VERSION", "CFV_KINDS", "CheckpointError", "CFVSlot", "cfv_layout", "cfv_from_layout",
           "save_checkpoint", "load_checkpoint", "load_cfv_checkpoint", "to_plain"]

FORMAT = "b4lc_torch.trainer_checkpoint"
VERSION = 1
#: Trainer checkpoints that hold a learned CFV reflex.
CFV_KINDS = ("emrl", "ppo")
_CFV_KEYS = ("theta", "centers_per_dim", "low", "high", "width_factor", "n_legs", "output_scale",
             "max_torque")


class CheckpointError(ValueError):
    """A checkpoint is missing, unreadable, or not of the expected layout (one-line message)."""


def to_plain(obj: Any, where: str = "checkpoint") -> Any:
    """``obj`` with containers turned into plain ``dict``/``list`` (OmegaConf containers,
    tuples, numpy scalars and paths converted); raises ``TypeError`` naming the entry for any
    value that ``torch.load(weights_only=True)`` could not read back."""
    if isinstance(obj, Tensor):
        return obj.detach().cpu().clone()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "item") and getattr(obj, "shape", None) == ():  # numpy scalar
        return obj.item()
    try:  # OmegaConf DictConfig / ListConfig, without importing omegaconf here
        from omegaconf import DictConfig, ListConfig, OmegaConf

        if isinstance(obj, (DictConfig, ListConfig)):
            obj = OmegaConf.to_container(obj, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v, f"{where}[{k!r}]") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"{where}: value of type {type(obj).__name__} cannot go into a weights_only checkpoint")


def save_checkpoint(path: str | Path, kind: str, state: Mapping[str, Any]) -> Path:
    """Write ``state`` (plus the format tag and ``kind``) to ``path`` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": FORMAT, "version": VERSION, "kind": kind, **to_plain(dict(state))}
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def load_checkpoint(path: str | Path, kind: str | tuple[str, ...] | None = None) -> dict[str, Any]:
    """Read a trainer checkpoint with plain ``torch.load`` (``weights_only=True``).

    Raises :class:`CheckpointError` (a one-line message) when the file is missing, cannot be
    read (truncated, corrupted, not a torch file), is not a b4lc_torch trainer checkpoint, or is
    of another ``kind`` than requested.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        ck = torch.load(path, map_location="cpu")
    except Exception as err:  # noqa: BLE001 - any unpickling/zip error means "unreadable"
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"checkpoint {path} is corrupted or not a torch checkpoint "
                              f"({type(err).__name__}: {msg[:200]})") from None
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a b4lc_torch trainer checkpoint "
                              f"(missing format tag {FORMAT!r})")
    if ck.get("version") != VERSION:
        raise CheckpointError(f"{path} has checkpoint version {ck.get('version')!r}, "
                              f"this code reads version {VERSION}")
    kinds = (kind,) if isinstance(kind, str) else kind
    if kinds is not None and ck.get("kind") not in kinds:
        raise CheckpointError(f"{path} is a {ck.get('kind')!r} checkpoint, expected "
                              f"{' or '.join(repr(k) for k in kinds)}")
    return ck


# ------------------------------------------------------------------------------- CFV slot
class CFVSlot(nn.Module):
    """Adapter from a :class:`CFVNetwork` to the B4LC ``cfv`` slot.

    The slot's signature is ``(state [B, 2, 3], error [B, 1], integral [B, 1]) -> [B, 2]``
    ankle torques (``[B, 2, n]`` with further swing-leg outputs, see ``B4LC._cfv_outputs``); the
    learned reflex of Eq. (10) uses the per-leg state only (``error`` and ``integral``, the PI
    baseline's inputs, are ignored).

    :attr:`episode_theta` selects the parameters: ``None`` uses the network's own (mean)
    ``theta``; a ``[B, n_params]`` tensor gives robot ``b`` of the batched env its own
    ``theta_b`` (K exploratory EM-RL episodes run side by side in one env, via the network's
    batched-theta forward).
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
    missing = [k for k in _CFV_KEYS if k not in layout]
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
    ``scripts/train.py trainer=emrl`` or ``trainer=ppo``; PPO's mean policy). Returns a :class:`CFVSlot` (an ``nn.Module`` with the
    slot signature ``(state [B,2,3], error [B,1], integral [B,1]) -> [B,2]``) holding the
    current mean policy parameters ``theta``, in eval mode, e.g.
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

