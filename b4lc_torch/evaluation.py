"""Batched evaluation episodes of a B4LC controller.

``run_episodes`` rolls out one episode of each robot (robot i seeded ``seed + i``, the closed
loop of :func:`b4lc_torch.rollout.rollout_batch`) of a preset or controller until every robot
has ended it (a fall, ``steps`` walking steps, or the time limit); ``evaluate_episodes``
summarises the episodes with :mod:`b4lc_torch.metrics.summary`, in this process or on workers.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tensordict import TensorDict, TensorDictBase

from b4lc_torch.control import load_controller
from b4lc_torch.control.controller import B4LC
from b4lc_torch.metrics.summary import episode_metrics, summarise_metrics
from b4lc_torch.rollout import rollout_batch
from suites import biped

__all__ = ["EpisodeProblem", "evaluate_episodes", "run_episodes"]


def run_episodes(controller: B4LC | str | Path = "hand_tuned", task: str = "walk", episodes: int = 10,
                 seed: int = 0, steps: int | None = 30, time_limit: float = 40.0,
                 max_height: float | None = None, cfv: str | None = None,
                 max_steps: int | None = None, progress: str | None = None, **env_kwargs) -> TensorDictBase:
    """Roll out ``episodes`` robots (robot i seeded ``seed + i``) with ``controller`` (a
    :class:`B4LC`, or a preset name / YAML path loaded with ``cfv``) and return the ``[B, T]``
    rollout tensordict of :func:`rollout_batch`.

    An episode ends at a fall, at ``steps`` walking steps (``step_limit``; ``None``: no limit)
    or after ``time_limit`` s. ``max_height`` (rough only) is the terrain height; further
    ``env_kwargs`` go to ``make_env``; ``progress`` names a bar (:func:`rollout_batch`).
    """
    if not isinstance(controller, B4LC):
        controller = load_controller(controller, cfv=cfv)
    if task not in biped.SUITE:
        raise ValueError(f"task must be one of {sorted(biped.SUITE)}, got {task!r}")
    kwargs = dict(env_kwargs)
    if task == "rough" and max_height is not None:
        kwargs["max_height"] = max_height
    if steps is not None:
        kwargs["step_limit"] = int(steps)
    return rollout_batch(controller, task, episodes, seed, time_limit=time_limit, max_steps=max_steps,
                         progress=progress, **kwargs)


class EpisodeProblem:
    """Evaluation episodes of a task, for :func:`evaluate_episodes` in this process or on workers
    (:func:`b4lc_torch.workers.make_workers`: a picklable ``functools.partial`` of this class).

    :meth:`robot_metrics` runs ``n`` robots seeded ``seed`` (:func:`run_episodes` with this
    problem's task, ``steps``, ``time_limit``, ``max_height`` and env kwargs) and returns their
    :func:`~b4lc_torch.metrics.summary.episode_metrics`; controllers are loaded once per (preset, cfv, ablation). ``progress``:
    a bar per batch (each worker its own) over the robots whose episode has ended.
    """

    def __init__(self, task: str = "walk", steps: int | None = 30, time_limit: float = 40.0,
                 max_height: float | None = None, compile: bool = False, progress: bool = False,
                 **env_kwargs):
        self.task, self.steps, self.time_limit, self.max_height = task, steps, time_limit, max_height
        self.compile, self.progress, self.env_kwargs = compile, progress, env_kwargs
        self._controllers = {}

    def controller(self, name: B4LC | str | Path, cfv: str | None = None, ablate: Sequence[str] = ()) -> B4LC:
        if isinstance(name, B4LC):
            return name
        key = (str(name), cfv, tuple(ablate))
        if key not in self._controllers:
            self._controllers[key] = load_controller(name, cfv=cfv, compile=self.compile,
                                                     ablate_units=list(ablate))
        return self._controllers[key]

    def robot_metrics(self, seed: int, n: int, controller: B4LC | str | Path = "hand_tuned",
                      cfv: str | None = None, ablate: Sequence[str] = (), push_force=None,
                      push_time=0.0, push_duration: float = 0.2) -> TensorDict:
        """``[n]`` :func:`~b4lc_torch.metrics.summary.episode_metrics`, plus ``pushed`` [n] with a push (``push_force`` N,
        ``push_time`` s after each robot's cyclic walking starts, one value or ``[n]``,
        :class:`~b4lc_torch.perturbations.CyclicPush`)."""
        from b4lc_torch.perturbations import CyclicPush

        policy = self.controller(controller, cfv, ablate)
        push = None if push_force is None else CyclicPush(push_force, push_time, push_duration)
        td = run_episodes(policy, task=self.task, episodes=n, seed=seed, steps=self.steps,
                          time_limit=self.time_limit, max_height=self.max_height, on_step=push,
                          progress=f"robots {seed}-{seed + n - 1}" if self.progress else None,
                          **self.env_kwargs)
        out = episode_metrics(td, steps=30 if self.steps is None else self.steps, v_ref=policy.v_ref)
        if push is not None:
            out.set("pushed", push.pushed)
        return out


def evaluate_episodes(controller: B4LC | str | Path, episodes: int, seed: int = 0, *, cfv: str | None = None,
                      ablate: Sequence[str] = (), push: dict | None = None, workers=None,
                      **problem_kwargs) -> dict:
    """:func:`~b4lc_torch.metrics.summary.summarise` of ``episodes`` robots (robot i seeded ``seed + i``) of ``controller``:
    on ``workers`` (from :func:`b4lc_torch.workers.make_workers` with a factory of
    :class:`EpisodeProblem` of the same ``problem_kwargs``; ``controller`` then a preset name or
    path) or, with ``workers=None``, in this process. ``push``: ``{"push_force", "push_time",
    "push_duration"}``; the result then has ``push.pushed``, the robots pushed. The same seeds
    give the same result, split or not."""
    kwargs = dict(controller=controller, cfv=cfv, ablate=tuple(ablate), **(push or {}))
    if workers is None:
        metrics = EpisodeProblem(**problem_kwargs).robot_metrics(seed, episodes, **kwargs)
    else:
        metrics = workers.run("robot_metrics", seed, episodes, **kwargs)
    steps = problem_kwargs.get("steps", 30)
    result = summarise_metrics(metrics, seed=seed, steps=30 if steps is None else steps)
    if push is not None:
        result["pushed"] = int(metrics["pushed"].sum())
    return result
