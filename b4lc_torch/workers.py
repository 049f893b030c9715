"""A batch of robot episodes split over worker processes.

Why processes: one process steps its whole batch's physics on all cores (the threads of
``mujoco.rollout``), but its control step -- the B4LC policy, the env's readings, TorchRL's
step bookkeeping, about 1 ms per control step whatever the batch size -- runs on one core
while the physics threads wait, and the physics waits for it in turn. W processes with a
share of the robots each overlap one process's control step with the others' physics. Measured
on 2 cores, 20 hand-tuned robots walking 30 steps: 1.95 ms per control step in one process
(2 physics threads), 1.5 ms with two processes of 10 robots (1 thread each).

Robot ``i`` of a batch seeded ``seed`` is seeded ``seed + i`` whichever process runs it, so a
split batch runs the same episodes as an unsplit one.
"""
from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import torch
from tensordict import TensorDict

__all__ = ["RobotWorkers", "default_threads", "split_robots"]

_PROBLEM = None  # the worker process's problem, built once by the pool's initializer


def _init_worker(factory: Callable[[], Any]) -> None:
    global _PROBLEM
    torch.set_num_threads(1)  # the worker's cores belong to its physics thread
    _PROBLEM = factory()


def _call(method: str, seed: int, n: int, kwargs: dict) -> TensorDict:
    return getattr(_PROBLEM, method)(seed, n, **kwargs)


def split_robots(n: int, parts: int) -> list[tuple[int, int]]:
    """``[start, stop)`` of ``parts`` contiguous, near-equal shares of ``n`` robots (none empty)."""
    parts = max(1, min(parts, n))
    bounds = [round(i * n / parts) for i in range(parts + 1)]
    return list(zip(bounds[:-1], bounds[1:]))


class RobotWorkers:
    """``workers`` processes (spawned), each holding the object ``factory()`` builds once.

    :meth:`run` calls ``obj.<method>(seed, n, **kwargs)`` -- a method that runs ``n`` robots,
    robot ``i`` seeded ``seed + i``, and returns a ``[n]`` TensorDict -- with the robots split
    into contiguous shares, one per process: share ``[a, b)`` gets ``seed + a``, ``b - a``, the
    rows ``a:b`` of every tensor in ``kwargs`` whose first dimension is ``n``, and the other
    ``kwargs`` as they are. The shares' TensorDicts are concatenated in robot order. An
    exception in a worker is raised here.

    ``factory`` must be picklable (e.g. a ``functools.partial`` of a class and plain arguments).
    """

    def __init__(self, factory: Callable[[], Any], workers: int):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = int(workers)
        self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_init_worker, initargs=(factory,))

    def run(self, method: str, seed: int, n: int, **kwargs) -> TensorDict:
        if self._pool is None:
            raise RuntimeError("RobotWorkers.run after close()")
        futures = []
        for a, b in split_robots(n, self.workers):
            share = {k: v[a:b] if isinstance(v, torch.Tensor) and v.ndim and v.shape[0] == n else v
                     for k, v in kwargs.items()}
            futures.append(self._pool.submit(_call, method, seed + a, b - a, share))
        return torch.cat([f.result() for f in futures])

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def __del__(self):
        self.close()


def default_threads(workers: int) -> int:
    """Physics threads per worker process: the cores shared out, at least one."""
    return max(1, (os.cpu_count() or 1) // workers)
