"""Heel strikes and gait cycles of a rollout (:mod:`b4lc_torch.metrics.episode` conventions).

* **Heel strike** (:func:`heel_strikes`) of leg ``l`` at row ``t``: the walking phase of the leg
  switches to ``WEIGHT_ACCEPTANCE`` during step ``t`` (``("next","b4lc","phase")[t, l] == 0`` and
  ``("b4lc","phase")[t, l] != 0``). A **gait cycle** of leg ``l`` is the rows
  ``[h_j, h_{j+1})`` between two consecutive heel strikes of that leg; only complete cycles (both
  heel strikes valid) count. Per-cycle metrics (Table I, :mod:`b4lc_torch.metrics.table1`) pool
  the cycles of both legs; :func:`normalised_cycle` resamples a signal onto the cycle's phase
  (Fig. 8).
"""
from __future__ import annotations

from typing import Callable, Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from b4lc_torch.control.phases import WEIGHT_ACCEPTANCE
from b4lc_torch.metrics.episode import _squeeze, episode_mask

__all__ = ["heel_strikes", "gait_cycles", "cycle_bounds", "normalised_cycle"]


def heel_strikes(td: TensorDictBase) -> torch.Tensor:
    """``[B, T, 2]`` bool: leg l's phase becomes ``WEIGHT_ACCEPTANCE`` during (valid) step t. The
    phase before the step is ``("b4lc", "phase")``; without it, the previous row's next phase."""
    nxt = td.get(("next", "b4lc", "phase"))
    if ("b4lc", "phase") in td.keys(True):
        prev = td.get(("b4lc", "phase"))
    else:
        prev = torch.cat([torch.full_like(nxt[:, :1], WEIGHT_ACCEPTANCE), nxt[:, :-1]], 1)
    return (nxt == WEIGHT_ACCEPTANCE) & (prev != WEIGHT_ACCEPTANCE) & episode_mask(td)[..., None]


def gait_cycles(td: TensorDictBase) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Per robot ``(left, right)``: the row indices of each leg's heel strikes (int64, sorted)."""
    hs = heel_strikes(td)
    return [tuple(torch.nonzero(hs[b, :, l]).flatten() for l in range(2)) for b in range(hs.shape[0])]


def cycle_bounds(td: TensorDictBase, legs: Sequence[int] = (0, 1)) -> list[list[tuple[int, int, int]]]:
    """Per robot the complete gait cycles ``(start, end, leg)`` (rows ``[start, end)``) of the
    given legs, sorted by start."""
    out = []
    for strikes in gait_cycles(td):
        cycles = [(int(s), int(e), l) for l in legs
                  for s, e in zip(strikes[l][:-1].tolist(), strikes[l][1:].tolist())]
        out.append(sorted(cycles))
    return out


def normalised_cycle(td: TensorDictBase, key_fn: Callable[[TensorDictBase], torch.Tensor] | NestedKey,
                     n_points: int = 100, legs: Sequence[int] = (0, 1)) -> dict:
    """Resample a per-step signal onto the gait-cycle phase 0-100 % (Fig. 8).

    ``key_fn(td)`` (or ``td.get(key_fn)`` for a key) is ``[B, T]`` or per leg ``[B, T, 2]``; a
    cycle of leg l uses column l of a per-leg signal. Each complete cycle ``[h_j, h_{j+1}]`` of the
    ``legs`` is sampled at ``n_points`` phases ``p = linspace(0, 1)`` by linear interpolation at
    the fractional row ``h_j + p (h_{j+1} - h_j)`` (every control step, not the 25 ms grid).

    Returns a dict: ``"phase"`` [n_points] in %, ``"cycles"`` (per robot ``[n_cycles, n_points]``),
    ``"mean"`` / ``"min"`` / ``"max"`` [B, n_points] over each robot's cycles (NaN rows without a
    cycle) and ``"pooled"``: ``{"mean", "min", "max"}`` [n_points] over all robots' cycles.
    """
    x = key_fn(td) if callable(key_fn) else td.get(key_fn)
    x = _squeeze(x).to(torch.float32)
    per_leg = x.ndim == 3
    p = torch.linspace(0.0, 1.0, n_points)
    B = x.shape[0]
    cycles, stats = [], {s: torch.full((B, n_points), float("nan")) for s in ("mean", "min", "max")}
    for b, bounds in enumerate(cycle_bounds(td, legs)):
        rows = []
        for s, e, l in bounds:
            sig = x[b, :, l] if per_leg else x[b]
            pos = s + p * (e - s)
            lo = pos.floor().long().clamp(max=sig.shape[0] - 1)
            hi = (lo + 1).clamp(max=sig.shape[0] - 1)
            w = pos - lo.to(pos.dtype)
            rows.append(sig[lo] * (1 - w) + sig[hi] * w)
        c = torch.stack(rows) if rows else torch.empty(0, n_points)
        cycles.append(c)
        if rows:
            stats["mean"][b], stats["min"][b], stats["max"][b] = c.mean(0), c.min(0).values, c.max(0).values
    allc = torch.cat(cycles) if cycles else torch.empty(0, n_points)
    nan = torch.full((n_points,), float("nan"))
    pooled = ({"mean": allc.mean(0), "min": allc.min(0).values, "max": allc.max(0).values}
              if allc.shape[0] else {"mean": nan, "min": nan.clone(), "max": nan.clone()})
    return {"phase": p * 100.0, "cycles": cycles, **stats, "pooled": pooled}
