"""A batched TorchRL env over N independent simulations of the ``biped`` suite task.

The N states live in one ``[N, nstate]`` array and are advanced by ``control_timestep`` with ONE
call of a persistent ``mujoco.rollout.Rollout`` per step: MuJoCo loops over robots and physics
steps in C on its own threads, without the GIL, so the Python cost of a step does not grow with
N. Readings, falls, rewards and step counts are then computed once for the whole batch with the
vectorised functions of :mod:`suites.readings`, the same ones the single-robot suite task uses.

Timing of the readings: joint, pelvis and time readings describe the state after the step;
the sensor readings (centre of mass, torso, feet, contact forces) come from the forward pass of
the step's last physics step, i.e. they lag by one physics step (1 ms), like a sensor delay.
"""
from __future__ import annotations

import bisect
import os
from collections.abc import Sequence

import mujoco
import numpy as np
import torch
from mujoco import rollout as mj_rollout
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

import suites
from suites import biped, readings

# Observation keys and widths, in the order they are packed into one float32 buffer per step.
OBS_DIMS = {
    "joint_pos": 21, "joint_vel": 21, "pelvis_pos": 3, "pelvis_rpy": 3, "pelvis_vel": 3,
    "pelvis_angvel": 3, "torso_rpy": 3, "torso_angvel": 3, "com": 3, "com_vel": 3, "xcom": 3,
    "foot_pos": 6, "foot_vel": 6, "foot_force": 4, "foot_grf": 6, "time": 1, "step_count": 1,
}
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS  # layout of a state row: time, qpos, qvel, ...
# Layout of a control row: ctrl [nu], qfrc_applied [nv], xfrc_applied [nbody, 6]. mj_step reads
# the applied forces from MjData, but a rollout sets MjData from its inputs, so they go in here.
CONTROL_SPEC = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
                   | mujoco.mjtState.mjSTATE_XFRC_APPLIED)
# A joint or body moving faster than this (rad/s, m/s) is a diverging simulation, not a robot.
MAX_SPEED = 1e4


class PhysicsView(Sequence):
    """``env.physics[i]``: robot i's dm_control ``Physics``.

    The batched state lives in arrays; a robot's ``Physics`` is brought up to date when it is
    first handed out and, from then on, after every step (one ``mj_forward``, so it renders the
    current pose), and whatever is written into it (a new pose, a push) is read back before the
    next step. Forces written into ``data.xfrc_applied`` / ``data.qfrc_applied`` act on every
    following step until changed (or until the robot's reset clears them), as in ``mj_step``.
    """

    def __init__(self, env: "BipedEnv"):
        self._env = env

    def __len__(self) -> int:
        return len(self._env._suite_envs)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        self._env._attach(int(i))
        return self._env._suite_envs[i].physics


class BipedEnv(EnvBase):
    """``batch_size=[num_envs]`` TorchRL env of the biped ``walk`` / ``rough`` / ``slope`` / ``steps`` tasks.

    Args:
        task: ``"walk"``, ``"rough"``, ``"slope"`` or ``"steps"``.
        num_envs: number of simulations N.
        seed: robot i's RNG (initial-state noise, terrain) is seeded with ``seed + i``.
        control_timestep: seconds per ``step`` (a multiple of the 1 ms physics step).
        time_limit: seconds after which an episode is truncated.
        num_threads: stepping threads (default: all cores, at most N).
        push_force: ``(fx, fy, fz)`` N on the pelvis (world frame, at its centre of mass), applied
            to every robot during the control steps that start in ``[push_time, push_time +
            push_duration)`` s of its episode (``None``: no push). The time counts from the reset
            (what the env knows), not from the controller's cyclic walking: to push T s into
            cyclic walking, add the time it takes to get there. The push adds to the forces
            written through ``env.physics[i]``.
        **task_kwargs: ``suites.biped.Biped`` arguments (``max_height``, ``slope_deg``, ``v_ref``,
            ``step_limit``...);
            ``terrain_seed`` (rough) may also be a sequence or tensor of one seed per robot.

    Each step reports the observations of :data:`OBS_DIMS` (``time`` is the time since the
    episode start, ``step_count`` the heel strikes so far), a reward, and ``terminated`` on a
    fall, a stall (see :class:`suites.biped.Biped`) or diverging physics (non-finite state,
    MuJoCo's own reset of an unstable simulation, or a speed above :data:`MAX_SPEED`),
    ``truncated`` on the time or step limit. ``env.physics[i]``
    is robot i's dm_control ``Physics`` (for rendering, or to push the robot; see
    :class:`PhysicsView`).

    A robot whose episode has ended is not simulated any further until it is reset (a batch
    of evaluation episodes costs only the physics of the robots still walking): its readings
    stay frozen, it keeps reporting ``done`` with the same ``terminated`` / ``truncated``, and
    its reward is 0.
    """

    def __init__(self, task: str = "walk", num_envs: int = 1, seed: int = 0,
                 control_timestep: float = biped.DEFAULT_CONTROL_TIMESTEP,
                 time_limit: float = biped.DEFAULT_TIME_LIMIT, num_threads: int | None = None,
                 push_force: Sequence[float] | None = None, push_time: float = 0.0,
                 push_duration: float = 0.2, device: str = "cpu", **task_kwargs):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if time_limit <= 0:
            raise ValueError(f"time_limit must be > 0, got {time_limit}")
        if push_force is not None:
            push_force = np.asarray(push_force, dtype=np.float64)
            if push_force.shape != (3,) or not np.isfinite(push_force).all():
                raise ValueError(f"push_force must be 3 finite numbers (N), got {push_force!r}")
            if not (np.isfinite(push_time) and push_time >= 0 and np.isfinite(push_duration)
                    and push_duration > 0):
                raise ValueError(f"push_time must be >= 0 and push_duration > 0, got "
                                 f"{push_time!r}, {push_duration!r}")
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.push_force, self.push_time, self.push_duration = push_force, push_time, push_duration
        env_kwargs = {"control_timestep": control_timestep}
        per_robot = [dict(task_kwargs, random=seed + i) for i in range(num_envs)]
        terrain = task_kwargs.get("terrain_seed")
        if terrain is not None and not isinstance(terrain, (int, np.integer)):
            terrain = [int(t) for t in terrain]
            if len(terrain) != num_envs:
                raise ValueError(f"terrain_seed: {len(terrain)} seeds for {num_envs} robots")
            for kwargs, t in zip(per_robot, terrain):
                kwargs["terrain_seed"] = t
        self._suite_envs = [suites.load("biped", task, task_kwargs=kwargs, environment_kwargs=env_kwargs)
                            for kwargs in per_robot]
        self.physics = PhysicsView(self)
        self.tasks = [e.task for e in self._suite_envs]
        self._models = [e.physics.model.ptr for e in self._suite_envs]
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
        self._stall = None if task0.stall is None else readings.StallDetector(num_envs, *task0.stall)
        self._allocate(model, num_envs, num_threads)
        self._make_specs(model)

    def _allocate(self, model, num_envs: int, num_threads: int | None) -> None:
        """The state, reading and rollout buffers of N robots, and the stepping threads."""
        n, nstate, k = num_envs, mujoco.mj_stateSize(model, STATE_SPEC), self.n_substeps
        # One row per robot: its state (time, qpos, qvel), then its sensordata; one gather of
        # these rows reads every observation (``step_count``, not in the rows, is written after).
        self._rows = np.zeros((n, nstate + model.nsensordata))
        self._state, self._sensordata = self._rows[:, :nstate], self._rows[:, nstate:]
        self._time = self._state[:, 0]
        self._qpos = self._state[:, 1:1 + model.nq]
        self._qvel_columns = slice(1 + model.nq, 1 + model.nq + model.nv)
        self._qvel = self._state[:, self._qvel_columns]
        self._packed = readings.PackedReadings(self._layout, 1, 1 + model.nq, nstate,
                                               extra={"time": 0, "step_count": 0})
        assert list(self._packed.slices) == list(OBS_DIMS)
        self._obs_dims = list(OBS_DIMS.values())
        # A step's gathered readings (scratch: the observations handed out are float32 copies)
        # and the named views of them that the done flags and the reward read.
        self._row = np.zeros((n, self._packed.index.size))
        self._readings = self._packed.split(self._row)
        # Rollout buffers: the initial states, controls held over the k physics steps, states and
        # sensors of each.
        self._start = np.zeros((n, nstate))
        self._ctrl = np.zeros((n, k, mujoco.mj_stateSize(model, CONTROL_SPEC)))
        self._torque = self._ctrl[..., :model.nu]
        self._applied = self._ctrl[..., model.nu:]
        self._qfrc = self._applied[..., :model.nv]
        self._xfrc = self._applied[..., model.nv:].reshape(n, k, model.nbody, 6)
        self._pelvis = model.body("pelvis").id
        self._states_out = np.zeros((n, k, nstate))
        self._sensors_out = np.zeros((n, k, model.nsensordata))
        self._attached_ids: list[int] = []  # sorted: the robots handed out through env.physics[i]
        # Physics time of one step, for the divergence test.
        self._step_time = self.n_substeps * model.opt.timestep
        # Done and not reset since (no longer simulated), and how it ended. Written in place (an
        # attribute set on this nn.Module costs more than the copy), never shared with outputs.
        self._ended, self._terminated = np.zeros((2, n), dtype=bool)
        self._steps = readings.StepCounter(n)
        self.num_threads = threads = min(num_threads or os.cpu_count() or 1, n)
        # One thread: the calling thread steps (no pool to wake up).
        self._rollout = mj_rollout.Rollout(nthread=threads if threads > 1 else 0)
        self._thread_datas = [mujoco.MjData(model) for _ in range(threads)]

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

    def _attach(self, i: int) -> None:
        ids, j = self._attached_ids, bisect.bisect_left(self._attached_ids, i)
        if j == len(ids) or ids[j] != i:
            self._write_physics(i)
            ids.insert(j, i)

    def _write_physics(self, i: int) -> None:
        physics = self._suite_envs[i].physics
        mujoco.mj_setState(self._models[i], physics.data.ptr, self._state[i], STATE_SPEC)
        mujoco.mj_forward(self._models[i], physics.data.ptr)

    def _read_physics(self, i: int) -> None:
        data = self._suite_envs[i].physics.data.ptr
        mujoco.mj_getState(self._models[i], data, self._state[i], STATE_SPEC)
        self._sensordata[i] = data.sensordata
        self._qfrc[i] = data.qfrc_applied
        self._xfrc[i] = data.xfrc_applied

    def _pushing(self) -> np.ndarray:
        """``[N]`` mask of the robots whose next control step starts inside the push window."""
        start = self.push_time - 1e-9  # episode times are sums of physics steps: T is inside
        return (self._time >= start) & (self._time < start + self.push_duration)

    def _advance(self, active: np.ndarray) -> np.ndarray:
        """Steps the ``active`` robots by ``control_timestep`` (one rollout call for all of them);
        returns the ``[N]`` mask of diverged simulations."""
        attached = self._attached_ids
        if attached or self.push_force is not None:
            self._applied[:] = 0.0  # a robot never handed out has no forces but the push
        for i in attached:
            self._read_physics(i)
        if self.push_force is not None:
            self._xfrc[self._pushing(), :, self._pelvis, :3] += self.push_force
        every = bool(active.all())
        if every:
            m, start, models, ctrl = len(active), self._start, self._models, self._ctrl
            np.copyto(start, self._state)
        else:
            idx = np.flatnonzero(active)
            m = idx.size
            if m == 0:
                return np.zeros(len(active), dtype=bool)
            start, models, ctrl = self._state[idx], [self._models[i] for i in idx], self._ctrl[idx]
        with np.errstate(invalid="ignore"):
            expected = start[:, 0] + self._step_time
        self._rollout.rollout(models, self._thread_datas, start, ctrl,
                              control_spec=CONTROL_SPEC, skip_checks=True, nstep=self.n_substeps,
                              initial_warmstart=None, state=self._states_out[:m],
                              sensordata=self._sensors_out[:m],
                              chunk_size=-(-m // len(self._thread_datas)))
        new = self._states_out[:m, -1]
        if every:
            self._state[:], self._sensordata[:] = new, self._sensors_out[:, -1]
        else:
            self._state[idx], self._sensordata[idx] = new, self._sensors_out[:m, -1]
        # MuJoCo resets a diverging simulation (time restarts) and the rollout stops there.
        stepped_diverged = (~(np.abs(new[:, 0] - expected) < 1e-6) | ~np.isfinite(new).all(-1)
                            | (np.abs(new[:, self._qvel_columns]).max(-1) > MAX_SPEED))
        for i in attached:
            self._write_physics(i)
        if every:
            return stepped_diverged
        diverged = np.zeros(len(active), dtype=bool)
        diverged[idx] = stepped_diverged
        return diverged

    def _observation(self, row: np.ndarray | None = None, **entries: torch.Tensor) -> TensorDict:
        """The observations of the gathered ``row`` (default: gathered now), one float32 buffer,
        in a TensorDict with ``entries``."""
        if row is None:
            row = self._packed.gather(self._rows)
        row[:, self._packed.slices["step_count"]] = self._steps.steps[:, None]
        packed = torch.from_numpy(row[:, :self._packed.width].astype(np.float32))
        entries.update(zip(OBS_DIMS, packed.split(self._obs_dims, dim=-1)))
        # Every entry is a fresh CPU tensor of the batch size: nothing for the checked
        # constructor to validate or move.
        return TensorDict._new_unsafe(entries, batch_size=self.batch_size, device=self.device,
                                      nested=False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self.step_robots(tensordict.get("action"))

    def step_robots(self, action: torch.Tensor, moving: np.ndarray | None = None) -> TensorDictBase:
        """What ``step`` returns, with only the robots of the ``[N]`` mask ``moving`` stepped
        (default: all). The others keep their state, readings, step count and done flags, and
        get reward 0: e.g. robots that reached their next CFV decision wait while the others
        walk on to theirs (:class:`~b4lc_torch.envs.reflex.ReflexEnv`)."""
        self._torque[:] = action.detach().cpu().numpy()[:, None]
        ended_before = self._ended.copy()
        held = ended_before if moving is None else ended_before | ~moving
        diverged = self._advance(~held)
        row, obs = self._packed.gather(self._rows, out=self._row), self._readings
        self._steps.update(self._time, obs["foot_force"], obs["foot_pos"])
        for i in np.flatnonzero(diverged):
            self._suite_envs[i].physics.diverged = True
        terminated = (diverged | (ended_before & self._terminated)
                      | readings.fallen(obs["pelvis_pos"], obs["pelvis_rpy"], **self._fall_limits,
                                      ground=self._ground_height(obs["pelvis_pos"][:, 0])))
        if self._stall is not None:
            terminated |= self._stall.update(self._time, self._qpos[:, 0]) & ~held
        truncated = self._time >= self.time_limit - 1e-9
        if self._step_limit is not None:
            truncated |= self._steps.steps >= self._step_limit
        truncated &= ~terminated
        done = terminated | truncated
        self._terminated[:], self._ended[:] = terminated, done
        reward = np.where(diverged | held, 0.0,
                          biped.walking_reward(obs["com_vel"][:, 0], obs["pelvis_rpy"], self._v_ref))
        return self._observation(row, reward=torch.from_numpy(reward.astype(np.float32))[:, None],
                                 terminated=torch.from_numpy(terminated)[:, None],
                                 truncated=torch.from_numpy(truncated)[:, None],
                                 done=torch.from_numpy(done)[:, None])

    def _ground_height(self, x: np.ndarray) -> np.ndarray:
        """Ground height under each robot's world ``x`` [N]: one profile for all robots, the
        steps starting at each robot's own edge (drawn anew every episode)."""
        task = self.tasks[0]
        edges = np.fromiter((t.step_edge for t in self.tasks), float, len(self.tasks)) if task.stairs else None
        return task.ground_height(x, edge=edges)

    def _step_proc_data(self, next_tensordict_out: TensorDictBase) -> TensorDictBase:
        # _step already returns the reward and every done key in their specs' shapes and dtypes:
        # EnvBase's completion of missing done keys and reshaping of the reward has nothing to do.
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict_out)
        return next_tensordict_out

    def _reset(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        mask = np.ones(self.batch_size[0], bool) if mask is None else mask.reshape(-1).cpu().numpy()
        for i in np.flatnonzero(mask):
            self._suite_envs[i].reset()
            self._read_physics(i)
        self._steps.reset(mask)
        if self._stall is not None:
            self._stall.reset(mask)
        self._ended[mask] = self._terminated[mask] = False
        false = torch.zeros(*self.batch_size, 1, dtype=torch.bool)
        return self._observation(terminated=false, truncated=false.clone(), done=false.clone())

    def _set_seed(self, seed: int | None) -> None:
        seed = 0 if seed is None else int(seed)
        for i, task in enumerate(self.tasks):
            task._random = np.random.RandomState(seed + i)  # dm_control tasks keep their RNG here

    def _runtime_arrays(self) -> dict[str, np.ndarray]:
        """The live arrays of :meth:`runtime_state` (written in place by :meth:`load_runtime_state`)."""
        arrays = {"rows": self._rows, "ended": self._ended, "terminated": self._terminated,
                  "steps": self._steps.steps, "airborne_since": self._steps._airborne_since}
        if self._stall is not None:
            arrays.update(stall_x0=self._stall._x0, stall_t0=self._stall._t0)
        return arrays

    def runtime_state(self) -> dict[str, torch.Tensor]:
        """Everything a step or a reset reads that the constructor does not set: the robots'
        states and readings, step and stall counters, done flags, the tasks' RNGs (the next
        episodes' initial noise and terrain) and this episode's terrain. Tensors only (a
        ``weights_only`` checkpoint holds them); :meth:`load_runtime_state` puts it back, so a
        run resumed mid-episode steps on bit-identically."""
        out = {k: torch.from_numpy(v.copy()) for k, v in self._runtime_arrays().items()}
        rngs = [t.random.get_state() for t in self.tasks]  # ('MT19937', keys, pos, has_gauss, gauss)
        out["rng_keys"] = torch.from_numpy(np.stack([r[1] for r in rngs]).astype(np.int64))
        out["rng_rest"] = torch.tensor([[r[2], r[3], r[4]] for r in rngs], dtype=torch.float64)
        out["hfield_top"] = torch.tensor([float(m.hfield_size[0][2]) for m in self._models], dtype=torch.float64)
        out["hfield"] = torch.from_numpy(np.stack([m.hfield_data for m in self._models]).astype(np.float64))
        out["step_edge"] = torch.tensor([t.step_edge for t in self.tasks], dtype=torch.float64)
        return out

    def load_runtime_state(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`runtime_state` (of an env built with the same arguments)."""
        for key, array in self._runtime_arrays().items():
            array[...] = state[key].numpy()
        keys, rest = state["rng_keys"].numpy().astype(np.uint32), state["rng_rest"].tolist()
        for i, (task, model) in enumerate(zip(self.tasks, self._models)):
            task.random.set_state(("MT19937", keys[i], int(rest[i][0]), int(rest[i][1]), rest[i][2]))
            model.hfield_size[0][2] = float(state["hfield_top"][i])
            model.hfield_data[:] = state["hfield"][i].numpy()
            if task.stairs:
                task.step_edge = float(state["step_edge"][i])
                biped.place_steps(model, task.step_edge, task.step_height, task.stairs, task.tread)
        for i in self._attached_ids:
            self._write_physics(i)

    def close(self, *, raise_if_closed: bool = True) -> None:
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None
        super().close(raise_if_closed=raise_if_closed)


def make_env(task: str = "walk", num_envs: int = 1, seed: int = 0, **kwargs) -> BipedEnv:
    """``BipedEnv(task, num_envs, seed, **kwargs)``: N biped simulations as one TorchRL env."""
    return BipedEnv(task=task, num_envs=num_envs, seed=seed, **kwargs)
