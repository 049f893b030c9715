"""Batched evaluation episodes of a B4LC controller: the closed loop and its Table I summary.

``rollout_batch`` runs one episode of each robot of a batched env (robot i seeded ``seed + i``)
until every robot has ended it (a fall, ``steps`` walking steps, or the time limit): evaluation,
the PSO problem and the EM-RL episodes all roll out through it. ``run_episodes`` does so for a
preset; ``evaluate_episodes`` summarises the episodes with :mod:`b4lc_torch.metrics.summary`.
"""
from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import EnvBase

from b4lc_torch.control.controller import B4LC
from b4lc_torch.control import load_controller
from b4lc_torch.envs import make_env
from b4lc_torch.metrics.summary import episode_metrics, summarise_metrics

__all__ = ["closed_loop_step", "rollout_batch", "EpisodeProblem", "evaluate_episodes", "run_episodes",
           "torch_threads"]


@contextlib.contextmanager
def torch_threads(n: int = 1):
    """Run the block with ``torch.set_num_threads(n)``, then restore the previous count.

    The controller's tensors are a few rows per robot: torch's intra-op worker threads gain
    nothing on them and only compete for the cores with the threads on which MuJoCo steps the
    robots (about 8 % of a PSO evaluation's wall time on 2 cores).
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def closed_loop_step(env: EnvBase, policy: B4LC, root: TensorDictBase, inputs: dict | None = None
                     ) -> tuple[TensorDictBase, TensorDictBase]:
    """One control step of ``policy`` on ``env`` without a primer transform: the step's row
    (``policy`` then ``env.step`` of ``root``) and the next root: the env's observations and the
    policy's next state, with the ``inputs`` entries carried over (a structure-only clone of
    ``"next"``, so the row stays as it was)."""
    td = env.step(policy(root))
    nxt = td.get("next").clone(recurse=False)
    del nxt["reward"]
    for key, value in (inputs or {}).items():
        nxt.set(key, value)
    return td, nxt


def rollout_batch(policy: B4LC, task: str = "walk", num_envs: int = 1, seed: int = 0, *,
                  time_limit: float = 40.0, max_steps: int | None = None,
                  inputs: dict | None = None, keys: Sequence[NestedKey] | None = None,
                  on_step: Callable[[EnvBase, TensorDictBase], None] | None = None,
                  progress: str | None = None, **env_kwargs) -> TensorDictBase:
    """One episode of each of ``num_envs`` robots (robot i seeded ``seed + i``), batched: the
    ``[B, T]`` tensordict of ``policy`` then ``env.step``, until every robot is done.

    The robots run in one :func:`~b4lc_torch.envs.make_env` env (``env_kwargs``: ``step_limit``,
    ``max_height``...); a robot whose episode has ended is frozen by the env until all are done (or ``max_steps`` control steps, default
    ``ceil(time_limit / dt) + 1``). ``inputs`` are extra root entries that every step carries,
    e.g. ``{("b4lc", "motor_params"): params}`` (one PSO particle per robot). ``keys``: keep
    only these entries of every step (default: all), e.g. :data:`~b4lc_torch.metrics.episode.FITNESS_KEYS`;
    stacking thousands of steps of every entry costs ~10 % of a PSO iteration. ``on_step(env, td)``
    is called after every step with its row, before the next one (e.g. to push robots through
    ``env.physics[i]`` once their controller reaches a mode, :class:`~b4lc_torch.perturbations.CyclicPush`).
    ``progress``: a tqdm bar of that name over the robots whose episode has ended (None: none).
    """
    from tqdm.auto import tqdm

    dt = policy.dt
    env = make_env(task, num_envs=int(num_envs), seed=int(seed), control_timestep=dt,
                   time_limit=float(time_limit), **env_kwargs)
    max_steps = math.ceil(time_limit / dt - 1e-9) + 1 if max_steps is None else int(max_steps)
    rows = []
    bar = tqdm(total=int(num_envs), desc=progress, unit="robot", disable=progress is None, dynamic_ncols=True)
    try:
        with torch.no_grad(), torch_threads(1):
            # One episode per robot and no auto-reset: the zero (standing) controller state is
            # set here once, which is what the policy's primer would do at each reset.
            td = env.reset().update(policy.state_spec(env.batch_size).zero())
            for key, value in (inputs or {}).items():
                td.set(key, value)
            for _ in range(max_steps):
                td, root = closed_loop_step(env, policy, td, inputs)
                if on_step is not None:
                    on_step(env, td)
                rows.append(td if keys is None else td.select(*keys))
                done = td.get(("next", "done"))
                if progress is not None:  # no extra reduction per step on the training loops' path
                    ended = int(done.sum())
                    if ended > bar.n:  # update(0) would redraw every 0.1 s, flooding a log file
                        bar.update(ended - bar.n)
                if bool(done.all()):
                    break
                td = root
    finally:
        bar.close()
        env.close()
    return torch.stack(rows, dim=1)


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
    if task not in ("walk", "rough", "slope"):
        raise ValueError(f"task must be 'walk' or 'rough', got {task!r}")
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
