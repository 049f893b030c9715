"""Trainer checkpoints: one file of tensors and plain values, written atomically.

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
and its current mean parameters ``theta``, from which
:func:`b4lc_torch.control.reflexes.cfv.load_cfv_checkpoint` rebuilds the module for the
controller's ``cfv`` slot. The checkpoints shipped with the project (``checkpoints/`` of the
repository, beside the package of an editable install) are found by name with :func:`shipped`.
This module imports only :mod:`torch`, so the controller can import it.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

__all__ = ["FORMAT", "VERSION", "SHIPPED_DIR", "CheckpointError", "save_checkpoint", "load_checkpoint",
           "shipped", "shipped_names", "to_plain"]

FORMAT = "b4lc_torch.trainer_checkpoint"
VERSION = 1
#: The shipped checkpoints: ``checkpoints/`` of the repository the package lives in.
SHIPPED_DIR = Path(__file__).resolve().parents[1] / "checkpoints"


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


def shipped_names() -> list[str]:
    """The names of the shipped checkpoints (``cfv_rough``, ...)."""
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.pt"))


def shipped(name: str) -> Path:
    """The path of the shipped checkpoint ``name`` (e.g. ``"cfv_rough"``), from any folder."""
    path = SHIPPED_DIR / f"{name}.pt"
    if not path.is_file():
        raise CheckpointError(f"no shipped checkpoint {name!r} in {SHIPPED_DIR} "
                              f"(shipped: {', '.join(shipped_names()) or 'none'})")
    return path


def _load_error(err: Exception) -> str:
    """What ``torch.load`` found wrong, without its advice to load unsafely (``weights_only=False``):
    a b4lc_torch checkpoint holds only tensors and plain values, which the safe load reads."""
    lines = [l.strip() for l in str(err).splitlines() if l.strip()]
    if lines and lines[0].startswith("Weights only load failed"):
        cause = [l for l in lines[1:] if not l.startswith(("Please file", "Check the documentation", "WeightsUnpickler"))]
        return (cause[0] if cause else "not a file of tensors and plain values")[:200]
    return (lines[0] if lines else type(err).__name__)[:200]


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
        raise CheckpointError(f"checkpoint {path} is corrupted or not a torch checkpoint "
                              f"({type(err).__name__}: {_load_error(err)})") from None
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
