"""A batched TorchRL env over N independent simulations of the ``biped`` suite task.

The N ``MjData`` are stepped from a thread pool (``mujoco.mj_step`` releases the GIL), each thread
advancing its own slice of robots by ``control_timestep``; readings, falls, rewards and step
counts are then computed once for the whole batch with the vectorised functions of
:mod:`suites.readings`, the same ones the single-robot suite task uses.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

import suites
from suites import biped, readings

# Observation keys and widths, in the order they are packed into one float32 buffer per step.
OBS_DIMS = {
    "joint_pos": 21, "joint_vel": 21, "pelvis_pos": 3, "pelvis_rpy": 3, "pelvis_vel": 3,
    "pelvis_angvel": 3, "torso_rpy": 3, "torso_angvel": 3, "com": 3, "com_vel": 3, "xcom": 3,
    "foot_pos": 6, "foot_vel": 6, "foot_force": 4, "time": 1, "step_count": 1,
}
# MuJoCo resets a diverging MjData to qpos0 and raises one of these warnings instead of failing.
_DIVERGENCE = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                mujoco.mjtWarning.mjWARN_BADQACC)]


class BipedEnv(EnvBase):
    """``batch_size=[num_envs]`` TorchRL env of the biped ``walk`` / ``rough`` tasks.

    Args:
        task: ``"walk"`` or ``"rough"``.
        num_envs: number of simulations N.
        seed: robot i's RNG (initial-state noise, terrain) is seeded with ``seed + i``.
        control_timestep: seconds per ``step`` (a multiple of the 1 ms physics step).
        time_limit: seconds after which an episode is truncated.
        num_threads: stepping threads (default: all cores, at most N).
        **task_kwargs: ``suites.biped.Biped`` arguments (``max_height``, ``v_ref``, ``step_limit``...).

    Each step reports the observations of :data:`OBS_DIMS` (``time`` is the time since the
    episode start, ``step_count`` the heel strikes so far), a reward, and ``terminated`` on a fall
    or diverging physics, ``truncated`` on the time or step limit. ``env.physics[i]`` is robot i's
    dm_control ``Physics`` (for rendering, or to push the robot).
    """

    def __init__(self, task: str = "walk", num_envs: int = 1, seed: int = 0,
                 control_timestep: float = biped.DEFAULT_CONTROL_TIMESTEP,
                 time_limit: float = biped.DEFAULT_TIME_LIMIT, num_threads: int | None = None,
                 device: str = "cpu", **task_kwargs):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if time_limit <= 0:
            raise ValueError(f"time_limit must be > 0, got {time_limit}")
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        env_kwargs = {"control_timestep": control_timestep}
        self._suite_envs = [suites.load("biped", task, task_kwargs={**task_kwargs, "random": seed + i},
                                        environment_kwargs=env_kwargs) for i in range(num_envs)]
        self.physics = [e.physics for e in self._suite_envs]
        self.tasks = [e.task for e in self._suite_envs]
        self._models = [p.model.ptr for p in self.physics]
        self._datas = [p.data.ptr for p in self.physics]
        model = self._models[0]
        self.n_substeps = round(control_timestep / model.opt.timestep)
        if self.n_substeps < 1 or abs(self.n_substeps * model.opt.timestep - control_timestep) > 1e-9:
            raise ValueError(f"control_timestep={control_timestep} must be a positive multiple of "
                             f"the physics timestep {model.opt.timestep}")
        self.control_timestep, self.time_limit, self.task_name = control_timestep, time_limit, task
        self._layout = readings.SensorLayout.from_model(model)
        task0 = self.tasks[0]
        self._fall_limits, self._v_ref, self._step_limit = (task0.fall_limits, task0.v_ref,
                                                            task0.step_limit)
        n = num_envs
        self._qpos = np.zeros((n, model.nq))
        self._qvel = np.zeros((n, model.nv))
        self._sensordata = np.zeros((n, model.nsensordata))
        self._time = np.zeros(n)
        self._warnings = np.zeros(n, dtype=np.int64)
        self._warnings_at_reset = np.zeros(n, dtype=np.int64)
        self._ctrl = np.zeros((n, model.nu))
        self._steps = readings.StepCounter(n)
        threads = min(num_threads or os.cpu_count() or 1, n)
        self._chunks = [range(i, n, threads) for i in range(threads)]
        self._pool = ThreadPoolExecutor(threads) if threads > 1 else None
        self._make_specs(model)

    def _make_specs(self, model) -> None:
        shape = self.batch_size
        self.observation_spec = Composite(
            {k: Unbounded(shape=(*shape, d), dtype=torch.float32) for k, d in OBS_DIMS.items()},
            shape=shape)
        low = torch.as_tensor(model.actuator_ctrlrange[:, 0], dtype=torch.float32)
        high = torch.as_tensor(model.actuator_ctrlrange[:, 1], dtype=torch.float32)
        self.action_spec = Bounded(low.expand(*shape, -1), high.expand(*shape, -1),
                                   shape=(*shape, model.nu), dtype=torch.float32)
        self.reward_spec = Unbounded(shape=(*shape, 1), dtype=torch.float32)
        done = Categorical(2, shape=(*shape, 1), dtype=torch.bool)
        self.done_spec = Composite(done=done, terminated=done.clone(), truncated=done.clone(),
                                   shape=shape)

    # -- simulation -------------------------------------------------------------------------

    def _advance(self, indices: range) -> None:
        # dm_control's order of calls: mj_step1 of this state already ran, so finish it with
        # mj_step2, and end with mj_step1 so that the sensors describe the new state.
        for i in indices:
            m, d = self._models[i], self._datas[i]
            d.ctrl[:] = self._ctrl[i]
            mujoco.mj_step2(m, d)
            if self.n_substeps > 1:
                mujoco.mj_step(m, d, nstep=self.n_substeps - 1)
            mujoco.mj_step1(m, d)
            self._read(i)

    def _read(self, i: int) -> None:
        d = self._datas[i]
        self._qpos[i], self._qvel[i], self._sensordata[i] = d.qpos, d.qvel, d.sensordata
        self._time[i] = d.time
        self._warnings[i] = sum(d.warning[w].number for w in _DIVERGENCE)

    def _observation(self, obs: dict[str, np.ndarray] | None = None) -> TensorDict:
        if obs is None:
            obs = readings.observe(self._qpos, self._qvel, self._sensordata, self._layout)
        obs["time"] = self._time[:, None]
        obs["step_count"] = self._steps.steps[:, None]
        packed = torch.from_numpy(np.concatenate([obs[k] for k in OBS_DIMS], axis=-1, dtype=np.float32))
        views = dict(zip(OBS_DIMS, packed.split(list(OBS_DIMS.values()), dim=-1)))
        return TensorDict(views, batch_size=self.batch_size, device=self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        np.copyto(self._ctrl, tensordict.get("action").detach().cpu().numpy())
        if self._pool is None:
            self._advance(self._chunks[0])
        else:
            list(self._pool.map(self._advance, self._chunks))
        obs = readings.observe(self._qpos, self._qvel, self._sensordata, self._layout)
        self._steps.update(self._time, obs["foot_force"], obs["foot_pos"])
        diverged = (self._warnings > self._warnings_at_reset) | ~np.isfinite(self._qpos).all(-1)
        for i in np.flatnonzero(diverged):
            self.physics[i].diverged = True
        terminated = diverged | readings.fallen(obs["pelvis_pos"], obs["pelvis_rpy"], **self._fall_limits)
        truncated = self._time >= self.time_limit - 1e-9
        if self._step_limit is not None:
            truncated |= self._steps.steps >= self._step_limit
        truncated &= ~terminated
        reward = np.where(diverged, 0.0, biped.walking_reward(obs["com_vel"][:, 0], obs["pelvis_rpy"],
                                                              self._v_ref))
        out = self._observation(obs)
        out.update({"reward": torch.as_tensor(reward, dtype=torch.float32)[:, None],
                    "terminated": torch.as_tensor(terminated)[:, None],
                    "truncated": torch.as_tensor(truncated)[:, None],
                    "done": torch.as_tensor(terminated | truncated)[:, None]})
        return out

    def _reset(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        mask = np.ones(self.batch_size[0], bool) if mask is None else mask.reshape(-1).cpu().numpy()
        for i in np.flatnonzero(mask):
            self._suite_envs[i].reset()
            self._read(i)
            self._warnings_at_reset[i] = self._warnings[i]
        self._steps.reset(mask)
        out = self._observation()
        false = torch.zeros(*self.batch_size, 1, dtype=torch.bool)
        out.update({"terminated": false, "truncated": false.clone(), "done": false.clone()})
        return out

    def _set_seed(self, seed: int | None) -> None:
        seed = 0 if seed is None else int(seed)
        for i, task in enumerate(self.tasks):
            task._random = np.random.RandomState(seed + i)  # dm_control tasks keep their RNG here

    def close(self, *, raise_if_closed: bool = True) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        super().close(raise_if_closed=raise_if_closed)


def make_env(task: str = "walk", num_envs: int = 1, seed: int = 0, **kwargs) -> BipedEnv:
    """``BipedEnv(task, num_envs, seed, **kwargs)``: N biped simulations as one TorchRL env."""
    return BipedEnv(task=task, num_envs=num_envs, seed=seed, **kwargs)
