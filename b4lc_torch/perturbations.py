"""Pushes timed from the controller's cyclic walking, for :func:`b4lc_torch.rollout.rollout_batch`.

The env's own ``push_time`` counts from the reset; walking initiation (standing, weight shift and
a first step until its heel strike) takes a different time on every robot, so a push meant for a
point of the gait is timed here from each robot's first control step in cyclic walking.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase

from b4lc_torch.control.modes import CYCLIC_WALKING

__all__ = ["CyclicPush", "DIRECTIONS"]

#: Tolerance (s) of a time reading: float32 spacing near 40 s is 4 µs, the physics step 1 ms.
TIME_TOL = 1e-5
_D = 0.5 ** 0.5
#: Unit push directions in the world frame (the biped walks along +x, +y is its left): the four
#: main ones, then the four diagonals.
DIRECTIONS = {"forward": (1.0, 0.0, 0.0), "backward": (-1.0, 0.0, 0.0),
              "left": (0.0, 1.0, 0.0), "right": (0.0, -1.0, 0.0),
              "forward-left": (_D, _D, 0.0), "forward-right": (_D, -_D, 0.0),
              "backward-left": (-_D, _D, 0.0), "backward-right": (-_D, -_D, 0.0)}


def _floats(x) -> torch.Tensor | None:
    """``x`` as a float64 tensor, ``None`` if it is not numbers."""
    try:
        return torch.as_tensor(x, dtype=torch.float64)
    except (TypeError, ValueError, RuntimeError):
        return None


class CyclicPush:
    """A ``rollout_batch(on_step=...)`` hook: ``force`` N (``(fx, fy, fz)``, world frame) on each
    robot's pelvis for ``duration`` s from ``time`` s after its cyclic walking starts.

    Cyclic walking starts at ``"time"`` of a robot's first row whose ``("next", "b4lc", "mode")``
    is cyclic walking (:func:`b4lc_torch.metrics.episode.cyclic_walking`). The force acts in the control
    steps that start in ``[start + time, start + time + duration)`` (written to
    ``env.physics[i].data.xfrc_applied``); the hook sees a row after its step, so a ``time``
    under one control step starts the push one step late. ``time`` may be one value per robot
    (``[B]``; NaN: no push). After the rollout, ``cyclic_start`` and ``push_start`` ``[B]`` hold
    each robot's times (NaN where not reached), ``pushed`` whether its push began. One hook per
    rollout.
    """

    def __init__(self, force: Sequence[float], time: float | Sequence[float] | torch.Tensor = 0.0,
                 duration: float = 0.2):
        f, t = _floats(force), _floats(time)
        if f is None or f.shape != (3,) or not torch.isfinite(f).all():
            raise ValueError(f"push_force must be [fx, fy, fz], 3 finite numbers (N), got {force!r}")
        if t is None or t.ndim > 1 or (t < 0).any() or torch.isinf(t).any():
            raise ValueError(f"push_time must be >= 0 s after cyclic walking starts, got {time!r}")
        d = _floats(duration)
        if d is None or d.ndim or not 0 < float(d) < float("inf"):
            raise ValueError(f"push_duration must be > 0 s, got {duration!r}")
        force, time, duration = f, t, float(d)
        self.force, self.time, self.duration = force.numpy(), time, duration
        self.cyclic_start = self.push_start = self.pushed = self._on = None

    def __call__(self, env: EnvBase, td: TensorDictBase) -> None:
        if self.cyclic_start is None:
            n = env.batch_size[0]
            if self.time.ndim and self.time.numel() != n:
                raise ValueError(f"push_time has {self.time.numel()} values for {n} robots")
            self.cyclic_start = torch.full((n,), float("nan"), dtype=torch.float64)
            self.push_start = torch.full((n,), float("nan"), dtype=torch.float64)
            self._on = torch.zeros(n, dtype=torch.bool)
            self.pushed = torch.zeros(n, dtype=torch.bool)
        cyclic = td.get(("next", "b4lc", "mode")).reshape(-1) == CYCLIC_WALKING
        first = cyclic & self.cyclic_start.isnan()
        self.cyclic_start[first] = td.get("time").reshape(-1)[first].double()
        start = self.cyclic_start + self.time
        self.push_start = torch.where(start.isnan(), self.push_start, start)
        # The next control step starts at this row's next time. Times are float32 readings of
        # sums of 1 ms physics steps: within TIME_TOL a step start is the push's start or end.
        t = td.get(("next", "time")).reshape(-1).double() + TIME_TOL
        on = (t >= start) & (t < start + self.duration)
        for i in torch.nonzero(on != self._on).flatten().tolist():
            # Only robots being pushed are handed out: env.physics[i] is kept in sync from then on.
            env.physics[i].named.data.xfrc_applied["pelvis", :3] = self.force if on[i] else 0.0
        self._on = on
        self.pushed |= on
