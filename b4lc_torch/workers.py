"""A batch of robot episodes split over worker processes: a local process pool or Ray actors.

Why processes: one process steps its whole batch's physics on all cores (the threads of
``mujoco.rollout``), but its control step -- the B4LC policy, the env's readings, TorchRL's
step bookkeeping -- runs on one core while the physics threads wait, and the physics waits for
it in turn. W processes with a share of the robots each overlap one process's control step with
the others' physics. Measured on 2 cores, 20 hand-tuned robots walking 30 steps: 1.95 ms per
control step in one process (2 physics threads), 1.5 ms with two processes of 10 robots (1
thread each).

Two backends run the same shares (:func:`make_workers` picks one by name):

* ``"local"`` -- :class:`RobotWorkers`, spawned processes on this machine;
* ``"ray"`` -- :class:`RayWorkers`, Ray actors of a local Ray (``address=None``) or of a running
  cluster (``address="auto"`` on one of its nodes, or ``"<head ip>:6379"``), one CPU each.

Robot ``i`` of a batch seeded ``seed`` is seeded ``seed + i`` whichever process or node runs it,
so a split batch runs the same episodes as an unsplit one, bit for bit.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import torch
from tensordict import TensorDict

__all__ = ["BACKENDS", "RayWorkers", "RobotWorkers", "check_backend", "check_ray_address",
           "default_threads", "make_workers", "split_robots"]

#: The backends :func:`make_workers` knows.
BACKENDS = ("local", "ray")

_PROBLEM = None  # the worker process's problem, built once by the pool's initializer


def _init_worker(factory: Callable[[], Any]) -> None:
    global _PROBLEM
    torch.set_num_threads(1)  # the worker's cores belong to its physics thread
    _PROBLEM = factory()


def _init_process(factory: Callable[[], Any]) -> None:
    # Ctrl-C reaches the whole process group: the parent stops the run and shuts the pool down.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _init_worker(factory)


def _call(method: str, seed: int, n: int, kwargs: dict) -> TensorDict:
    return getattr(_PROBLEM, method)(seed, n, **kwargs)


def split_robots(n: int, parts: int) -> list[tuple[int, int]]:
    """``[start, stop)`` of ``parts`` contiguous, near-equal shares of ``n`` robots (none empty)."""
    parts = max(1, min(parts, n))
    bounds = [round(i * n / parts) for i in range(parts + 1)]
    return list(zip(bounds[:-1], bounds[1:]))


class _SplitWorkers:
    """What both backends share: :meth:`run` splits the robots into one contiguous share per
    worker and concatenates the shares' TensorDicts in robot order."""

    workers: int

    def run(self, method: str, seed: int, n: int, **kwargs) -> TensorDict:
        """``obj.<method>(seed, n, **kwargs)`` -- a method that runs ``n`` robots, robot ``i``
        seeded ``seed + i``, and returns a ``[n]`` TensorDict -- over the workers: share
        ``[a, b)`` gets ``seed + a``, ``b - a``, the rows ``a:b`` of every tensor in ``kwargs``
        whose first dimension is ``n``, and the other ``kwargs`` as they are. An exception in a
        worker is raised here."""
        if not self._open():
            raise RuntimeError(f"{type(self).__name__}.run after close()")
        handles = []
        for w, (a, b) in enumerate(split_robots(n, self.workers)):
            share = {k: v[a:b] if isinstance(v, torch.Tensor) and v.ndim and v.shape[0] == n else v
                     for k, v in kwargs.items()}
            handles.append(self._submit(w, method, seed + a, b - a, share))
        return torch.cat(self._results(handles))

    def __del__(self):
        self.close()


class RobotWorkers(_SplitWorkers):
    """``workers`` processes on this machine (spawned), each holding the object ``factory()``
    builds once; :meth:`run` splits a batch over them.

    ``factory`` must be picklable (e.g. a ``functools.partial`` of a class and plain arguments).
    """

    def __init__(self, factory: Callable[[], Any], workers: int):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = int(workers)
        self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_init_process, initargs=(factory,))

    def _open(self) -> bool:
        return self._pool is not None

    def _submit(self, worker, method, seed, n, share):
        return self._pool.submit(_call, method, seed, n, share)

    def _results(self, handles) -> list[TensorDict]:
        return [f.result() for f in handles]

    def close(self) -> None:
        if getattr(self, "_pool", None) is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


class _RobotActor:
    """A Ray actor holding ``factory()`` (the body of a :class:`RobotWorkers` process)."""

    def __init__(self, factory: Callable[[], Any]):
        _init_worker(factory)

    def call(self, method: str, seed: int, n: int, kwargs: dict) -> TensorDict:
        return _call(method, seed, n, kwargs)

    def node(self) -> str:
        import ray

        return ray.get_runtime_context().get_node_id()


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ValueError("backend=ray needs the ray package: pip install 'ray>=2.60,<2.61'") from None
    return ray


class RayWorkers(_SplitWorkers):
    """``workers`` Ray actors (one CPU each, spread over the cluster's nodes), each holding the
    object ``factory()`` builds once; the same :meth:`run` as :class:`RobotWorkers`.

    Ray is started here unless this process is already connected to one: ``address=None``
    starts a local Ray on this machine; ``"auto"`` joins the cluster this machine is a node of
    (``ray start --head`` / ``ray start --address=...``), ``"<ip>:<port>"`` the one there.
    Every node needs this project installed (the actors import ``b4lc_torch``).
    ``setting`` names the worker count in errors (e.g. ``trainer.workers``).
    """

    def __init__(self, factory: Callable[[], Any], workers: int, address: str | None = None,
                 setting: str = "workers"):
        if workers < 1:
            raise ValueError(f"{setting} must be >= 1, got {workers}")
        ray = _import_ray()
        self.workers, self._ray, self._actors = int(workers), ray, None
        if not ray.is_initialized():
            try:
                if address is None:
                    ray.init(address="local", include_dashboard=False, log_to_driver=False)
                else:
                    ray.init(address=address, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as e:
                raise ValueError(f"ray.address={address!r}: cannot connect to a Ray cluster "
                                 f"({' '.join(str(e).split())[:200]})") from None
        cpus = ray.cluster_resources().get("CPU", 0)
        if self.workers > cpus:  # the actors would wait for CPUs forever
            raise ValueError(f"{setting}={self.workers}: the Ray cluster has {cpus:g} CPUs "
                             f"(one actor per CPU)")
        actor = ray.remote(num_cpus=1, scheduling_strategy="SPREAD")(_RobotActor)
        self._actors = [actor.remote(factory) for _ in range(self.workers)]

    def _open(self) -> bool:
        return self._actors is not None

    def _submit(self, worker, method, seed, n, share):
        return self._actors[worker].call.remote(method, seed, n, share)

    def _results(self, handles) -> list[TensorDict]:
        return self._ray.get(handles)

    def nodes(self) -> list[str]:
        """The Ray node id of each actor (where its share of the robots runs)."""
        return self._ray.get([a.node.remote() for a in self._actors])

    def close(self) -> None:
        if getattr(self, "_actors", None) is not None:
            for a in self._actors:
                self._ray.kill(a)
            self._actors = None


def check_backend(value: Any, setting: str = "trainer.backend") -> str:
    """``value`` if it names a backend, else a ``ValueError`` naming ``setting``."""
    if value not in BACKENDS:
        raise ValueError(f"{setting}: must be one of {list(BACKENDS)}, got {value!r}")
    return value


def check_ray_address(value: Any, setting: str = "ray.address") -> str | None:
    """``None`` (start a local Ray) or a non-empty address string (``auto``, ``<ip>:<port>``)."""
    if value is not None and (not isinstance(value, str) or not value.strip()):
        raise ValueError(f"{setting}: must be null (start a local Ray) or a cluster address such "
                         f"as auto or <head ip>:6379, got {value!r}")
    return value


def make_workers(factory: Callable[[], Any], workers: int, backend: str = "local",
                 address: str | None = None, setting: str = "workers") -> _SplitWorkers | None:
    """The workers of ``backend`` (:data:`BACKENDS`) for ``workers`` shares of a batch, or
    ``None`` for one local share: run it in this process. ``address``: Ray's (``ray`` only)."""
    check_backend(backend, "backend")
    if backend == "ray":
        return RayWorkers(factory, workers, address, setting=setting)
    if workers < 1:
        raise ValueError(f"{setting} must be >= 1, got {workers}")
    return RobotWorkers(factory, workers) if workers > 1 else None


def default_threads(workers: int, backend: str = "local") -> int:
    """Physics threads per worker: this machine's cores shared out (``local``, at least one),
    or the one CPU a Ray actor holds."""
    if backend == "ray":
        return 1
    return max(1, (os.cpu_count() or 1) // workers)
