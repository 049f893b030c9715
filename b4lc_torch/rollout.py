"""The closed loop of B4LC and the batched biped: the one place where a controller drives the env.

Evaluation (:mod:`b4lc_torch.evaluation`), rendering (:mod:`b4lc_torch.render`), the PSO and
EM-RL trainers and the CFV reflex env (:class:`~b4lc_torch.envs.reflex.ReflexEnv`) all step
through :func:`advance`; :func:`rollout_batch` runs whole episodes with it.

One control step is ``policy(root)`` then :func:`advance`: the env steps the robots with the
policy's torques (:meth:`~b4lc_torch.envs.batched.BipedEnv.step_robots`, directly: the generic
``EnvBase.step`` and ``step_mdp`` would only check and copy what the loop already has), the row
gets the env's output under ``"next"`` beside the policy's next state, and the next root is the
env's observations with that state.
"""
from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from b4lc_torch.control.controller import B4LC

if TYPE_CHECKING:  # the envs package imports this module for its reflex env
    from b4lc_torch.envs.batched import BipedEnv

__all__ = ["advance", "closed_loop_step", "hold_state", "rollout_batch", "torch_threads"]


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


def advance(env: BipedEnv, td: TensorDictBase, robots: np.ndarray | None = None,
            inputs: dict | None = None) -> tuple[TensorDictBase, TensorDictBase]:
    """Step ``env`` with the policy's output ``td`` (its ``"action"`` and next controller state
    ``("next", "b4lc")``): the step's row (``td`` with the env's output, reward and done flags
    under ``"next"``) and the next root (the env's observations and the controller state,
    ``inputs`` carried over). ``robots``: a ``[N]`` mask of the robots to step (default: all);
    the others keep their readings and their controller state (``td``'s root state)."""
    state = td.get(("next", "b4lc"))
    if robots is not None:
        state = hold_state(torch.from_numpy(robots), state, td.get("b4lc"))
    out = env.step_robots(td.get("action"), robots)
    out.set("b4lc", state)
    td.set("next", out)
    root = out.clone(recurse=False)  # the structure only: the policy writes into the root
    del root["reward"]
    for key, value in (inputs or {}).items():
        root.set(key, value)
    return td, root


def hold_state(mask: torch.Tensor, new: TensorDictBase, old: TensorDictBase) -> TensorDictBase:
    """The controller state ``new`` for the robots of the ``[N]`` ``mask``, ``old``'s for the others
    (``old`` may hold further entries: only ``new``'s keys are read)."""
    return new.apply(lambda n, o: torch.where(mask.view(-1, *[1] * (n.ndim - 1)), n, o), old.select(*new.keys()))


def closed_loop_step(env: BipedEnv, policy: B4LC, root: TensorDictBase, inputs: dict | None = None
                     ) -> tuple[TensorDictBase, TensorDictBase]:
    """One control step of every robot: :func:`advance` of ``policy(root)``."""
    return advance(env, policy(root), inputs=inputs)


def rollout_batch(policy: B4LC, task: str = "walk", num_envs: int = 1, seed: int = 0, *,
                  time_limit: float = 40.0, max_steps: int | None = None,
                  inputs: dict | None = None, keys: Sequence[NestedKey] | None = None,
                  on_step: Callable[[BipedEnv, TensorDictBase], None] | None = None,
                  progress: str | None = None, **env_kwargs) -> TensorDictBase:
    """One episode of each of ``num_envs`` robots (robot i seeded ``seed + i``), batched: the
    ``[B, T]`` tensordict of ``policy`` then the env's step, until every robot is done.

    The robots run in one :func:`~b4lc_torch.envs.make_env` env (``env_kwargs``: ``step_limit``,
    ``max_height``...); a robot whose episode has ended is frozen by the env until all are done
    (or ``max_steps`` control steps, default ``ceil(time_limit / dt) + 1``). ``inputs`` are extra
    root entries that every step carries, e.g. ``{("b4lc", "motor_params"): params}`` (one PSO
    particle per robot). ``keys``: keep only these entries of every step (default: all), e.g.
    :data:`~b4lc_torch.metrics.FITNESS_KEYS`; stacking thousands of steps of every entry costs
    ~10 % of a PSO iteration. ``on_step(env, td)`` is called after every step with its row,
    before the next one (e.g. to push robots through ``env.physics[i]`` once their controller
    reaches a mode, :class:`~b4lc_torch.perturbations.CyclicPush`, or to render them).
    ``progress``: a tqdm bar of that name over the robots whose episode has ended (None: none).
    """
    from tqdm.auto import tqdm

    from b4lc_torch.envs.batched import make_env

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
            for k in range(max_steps):
                td, root = closed_loop_step(env, policy, td, inputs)
                if k == 0 and progress is not None:
                    bar.reset()  # the ETA counts from here, after a compiled policy's compilation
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
