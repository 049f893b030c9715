"""The ``biped`` domain: a 21-DoF, 1.8 m, 75 kg humanoid walking on flat, rough or sloped ground.

Built like ``dm_control/suite/walker.py``: a ``Physics`` with named readings, one ``Task`` class,
and tasks as functions (``walk``, ``rough``, ``slope``, ``steps``) registered in ``SUITE``.

Actions are joint torques in N m, bounded by the actuators' ``ctrlrange`` (B4LC computes
torques), not dm_control's benchmark convention of [-1, 1]. For learning code that expects
[-1, 1], wrap the env: ``dm_control.suite.wrappers.action_scale.Wrapper(env, -1, 1)`` here, or
``TransformedEnv(make_env(...), torchrl.envs.ActionScaling())`` for the batched TorchRL env;
both map 1 to the torque limit.

Time steps (defaults): physics 1 ms (``biped.xml``), control 2 ms (500 Hz torque feedback); a probe
fell within a few steps at 250 Hz and 1 ms physics was the most robust.
"""
from __future__ import annotations

import collections
import os

import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_control import mujoco
from dm_control.mujoco.wrapper import mjbindings

from suites import readings, terrain

_XML = os.path.join(os.path.dirname(__file__), "biped.xml")

DEFAULT_CONTROL_TIMESTEP = 0.002
DEFAULT_PHYSICS_TIMESTEP = 0.001  # biped.xml's; 2 ms also walks, 1 ms is the most robust
DEFAULT_TIME_LIMIT = 30.0
V_REF = 1.2  # m/s, paper Section VI-A
MAX_SLOPE_DEG = 30.0  # steeper than any walking slope; keeps the ground boxes well-posed
# Standing pose: slight knee flexion, ankle compensates so the sole stays flat.
STANDING_POSE = {"knee": 0.10, "ankle_y": -0.05, "hip_y": -0.05}

SUITE = containers.TaggedTasks()


# The rough patch sits this far below the floor: where the terrain is flat the floor alone
# carries the feet (so flat ground feels the same in ``walk`` and ``rough``), structures rise
# through it.
PATCH_DEPTH = 0.003


_FLOOR = '<geom name="floor" type="plane" size="60 10 0.1" material="grid" contype="1" conaffinity="2"/>'
# Slope ground: two boxes this long (half-length) and thick (half-thickness), wide as the floor.
SLOPE_HALF_LENGTH, SLOPE_HALF_THICKNESS = 60.0, 0.5
# Steps ground: the flat start and the last tread are boxes this long (half-length); every box is
# this thick (half-thickness) below its top.
STEP_HALF_LENGTH, STEP_HALF_THICKNESS = 60.0, 1.0
MAX_STEP_HEIGHT = 0.3  # m, higher than any step a walk can take; keeps the boxes well-posed


def get_model_and_assets(rough: bool = False, slope_deg: float = 0.0, slope_start: float = 0.0,
                         stairs: int = 0):
    """The MJCF string and its (empty) asset dict, as dm_control suites return them.

    ``rough`` makes the heightfield patch collide, just below the floor. This is decided at
    compile time: MuJoCo ignores collision filters changed on a compiled model.
    A non-zero ``slope_deg`` replaces the floor plane by a flat box up to x = ``slope_start`` and
    a box inclined by ``slope_deg`` (> 0 uphill) beyond it: a plane is a half-space, which
    would also rise above the flat start of a downhill slope. ``stairs`` > 0 replaces it by the
    flat start and that many step boxes, which :func:`place_steps` moves into place each episode.
    """
    with open(_XML) as f:
        xml = f.read()
    if rough:
        xml = xml.replace('pos="14 0 -10" material="terrain"\n          contype="0" conaffinity="0"',
                          f'pos="14 0 {-PATCH_DEPTH}" material="terrain" contype="1" conaffinity="2"')
    if slope_deg:
        xml = xml.replace(_FLOOR, _slope_geoms(np.radians(slope_deg), slope_start))
    if stairs:
        xml = xml.replace(_FLOOR, _step_geoms(stairs))
    return xml, {}


def _slope_geoms(angle: float, start: float) -> str:
    length, thick = SLOPE_HALF_LENGTH, SLOPE_HALF_THICKNESS
    flat_half = (start + length) / 2  # the flat box spans x in [-length, start]
    # The incline's top face starts at (start, 0): centre = start + length * along - thick * normal.
    cx = start + length * np.cos(angle) + thick * np.sin(angle)
    cz = length * np.sin(angle) - thick * np.cos(angle)
    ground = 'material="grid" contype="1" conaffinity="2"'
    return (f'<geom name="floor" type="box" pos="{start - flat_half} 0 {-thick}" '
            f'size="{flat_half} 10 {thick}" {ground}/>\n'
            f'    <geom name="slope" type="box" pos="{cx} 0 {cz}" euler="0 {-angle} 0" '
            f'size="{length} 10 {thick}" {ground}/>')


def _step_geoms(stairs: int) -> str:
    """The flat start and ``stairs`` step boxes, placeholders that :func:`place_steps` sizes and places."""
    names = ["floor"] + [f"step_{k}" for k in range(1, stairs + 1)]
    return "\n    ".join(f'<geom name="{name}" type="box" material="grid" contype="1" conaffinity="2" '
                          f'size="{STEP_HALF_LENGTH} 10 {STEP_HALF_THICKNESS}"/>' for name in names)


def place_steps(model, edge: float, step_height: float, stairs: int, tread: float) -> None:
    """Moves the ``steps`` ground of a compiled ``model`` (``mujoco.MjModel``) into place: flat
    up to x = ``edge``, then ``stairs`` steps of ``step_height`` m (> 0 up), each ``tread`` m
    long but the last, which goes on. The boxes abut, so a step down is a real drop."""
    ends = [edge + k * tread for k in range(stairs)] + [edge + (stairs - 1) * tread + 2 * STEP_HALF_LENGTH]
    starts = [edge - 2 * STEP_HALF_LENGTH] + ends[:-1]
    for k, (x0, x1) in enumerate(zip(starts, ends)):
        g = model.geom("floor" if k == 0 else f"step_{k}").id
        model.geom_size[g, 0] = (x1 - x0) / 2
        model.geom_pos[g] = ((x0 + x1) / 2, 0.0, k * step_height - STEP_HALF_THICKNESS)
        model.geom_sameframe[g] = 0  # a geom at its body's origin would ignore geom_pos
        model.geom_rbound[g] = np.linalg.norm(model.geom_size[g])  # the collision filters' bounds
        model.geom_aabb[g, 3:] = model.geom_size[g]
    # The world body's bounding-volume tree (midphase) was built from the compiled geoms and does
    # not follow them; the broad phase reads each geom's own bounds every step.
    model.opt.disableflags |= mjbindings.enums.mjtDisableBit.mjDSBL_MIDPHASE


class Physics(mujoco.Physics):
    """Biped physics with named readings (all world frame, SI units)."""

    diverged = False

    def _layout(self) -> readings.SensorLayout:
        if getattr(self, "_sensor_layout", None) is None:
            self._sensor_layout = readings.SensorLayout.from_model(self.model.ptr)
        return self._sensor_layout

    def readings(self) -> dict[str, np.ndarray]:
        """Every observation of :func:`suites.readings.observe` for this robot."""
        d = self.data
        if getattr(self, "_packed_readings", None) is None:
            nq, nv = self.model.nq, self.model.nv
            self._packed_readings = readings.PackedReadings(self._layout(), 0, nq, nq + nv)
        return readings.observe(d.qpos, d.qvel, d.sensordata, self._layout(), self._packed_readings)

    def com_position(self) -> np.ndarray:
        return self._layout()(self.data.sensordata, "com")

    def com_velocity(self) -> np.ndarray:
        return self._layout()(self.data.sensordata, "com_vel")

    def xcom(self) -> np.ndarray:
        """Extrapolated centre of mass x + v / ω0, ω0 = sqrt(g / l)."""
        return readings.xcom(self.com_position(), self.com_velocity())

    def pelvis_orientation(self) -> np.ndarray:
        """Roll, pitch, yaw of the pelvis (rad)."""
        return readings.quat_to_rpy(self.data.qpos[3:7])

    def pelvis_angular_velocity(self) -> np.ndarray:
        return self._layout()(self.data.sensordata, "pelvis_angvel")

    def pelvis_height(self) -> float:
        return float(self.data.qpos[2])

    def joint_angles(self) -> np.ndarray:
        return self.data.qpos[7:].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[6:].copy()

    def foot_forces(self) -> np.ndarray:
        """Normal contact force (N) under [heel, toe] of the [left, right] foot, shape [2, 2]."""
        names = ("heel_left", "toe_left", "heel_right", "toe_right")
        return self._layout()(self.data.sensordata, *names).reshape(2, 2)

    def foot_positions(self) -> np.ndarray:
        """Sole centre of the [left, right] foot, shape [2, 3]."""
        return self._layout()(self.data.sensordata, "sole_left", "sole_right").reshape(2, 3)

    def forward_speed(self) -> float:
        """Forward (x) velocity of the centre of mass."""
        return float(self.com_velocity()[0])

    def step(self, nstep: int = 1) -> None:
        """Steps like dm_control, but a diverging simulation sets ``diverged`` instead of raising.

        The task then ends the episode as a fall (see ``Biped.get_termination``).
        """
        try:
            super().step(nstep)
        except control.PhysicsError:
            self.diverged = True
        if not np.all(np.isfinite(self.data.qpos)):
            self.diverged = True


def set_terrain(physics: Physics, heights: np.ndarray) -> None:
    """Writes ``heights`` (metres above the floor, [nrow, ncol]) into the ground patch."""
    model = physics.model
    field = np.where(heights > 0, heights + PATCH_DEPTH, 0.0)  # flat cells stay under the floor
    top = max(float(field.max()), 1e-4)
    model.hfield_size[0][2] = top
    model.hfield_data[:] = (field / top).ravel()
    if physics._contexts:  # a renderer already exists: upload the new heights (never create one)
        with physics.contexts.gl.make_current() as ctx:
            ctx.call(mjbindings.mjlib.mjr_uploadHField, model.ptr, physics.contexts.mujoco.ptr, 0)


class Biped(base.Task):
    """Walk forward at ``v_ref`` from standing, on flat ground or on rough ground.

    Episodes end (termination, discount 0) on a fall: pelvis pitch beyond ``max_pitch``, roll
    beyond ``max_roll`` or pelvis below ``min_height`` (paper Section V-A), a diverging
    simulation, or a stall: the pelvis advanced less than ``stall_distance`` m during a whole
    ``stall_window`` s (``None``: never). ``step_limit`` (walking steps, None = unlimited) ends
    it as success (truncation). Rough ground: structures up to ``max_height`` m, ``density`` of
    them per m² (:func:`suites.terrain.structures`), from ``terrain_seed`` or the task's RNG.
    Slope: an incline of ``slope_deg`` degrees (> 0 uphill) from x = ``flat_length`` m on; the
    fall test then measures the pelvis height above the ground under it (:meth:`ground_height`).
    Steps (``stairs`` > 0): flat up to an edge drawn each episode from the task's RNG, uniform in
    ``step_range`` m, then ``stairs`` steps of ``step_height`` m (> 0 up, < 0 down) and
    ``tread`` m; the fall test measures from the tread under the pelvis.
    """

    def __init__(self, max_height: float = 0.0, terrain_seed: int | None = None,
                 v_ref: float = V_REF, init_noise: float = 0.02, flat_length: float = 3.5,
                 max_pitch: float = 0.8, max_roll: float = 0.6, min_height: float = 0.6,
                 step_limit: int | None = None, stall_window: float | None = 2.0,
                 stall_distance: float = 0.2, density: float = terrain.DENSITY, rough: bool = False,
                 slope_deg: float = 0.0, step_height: float = 0.0, stairs: int = 0,
                 step_range: tuple[float, float] = (2.5, 3.5), tread: float = 0.3, random=None):
        checks = {"max_height": max_height, "density": density, "v_ref": v_ref, "init_noise": init_noise,
                  "flat_length": flat_length, "max_pitch": max_pitch, "max_roll": max_roll,
                  "min_height": min_height, "stall_distance": stall_distance}
        for key, value in checks.items():
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"biped task kwarg {key!r} must be finite and >= 0, got {value!r}")
        if not abs(slope_deg) < MAX_SLOPE_DEG:
            raise ValueError(f"biped task kwarg 'slope_deg' must be within ±{MAX_SLOPE_DEG}, "
                             f"got {slope_deg!r}")
        if rough and slope_deg:  # the rough patch lies on the flat floor
            raise ValueError("biped 'rough' ground is level: use the 'slope' task for slope_deg")
        self._check_steps(step_height, stairs, step_range, tread, rough or bool(slope_deg) or max_height > 0)
        if step_limit is not None and step_limit < 1:
            raise ValueError(f"biped task kwarg 'step_limit' must be >= 1 or None, got {step_limit!r}")
        self.max_height, self.terrain_seed, self.rough = float(max_height), terrain_seed, rough
        self.v_ref, self.init_noise, self.flat_length = v_ref, init_noise, flat_length
        self.density, self.slope_deg = float(density), float(slope_deg)
        self.step_height, self.stairs, self.tread = float(step_height), int(stairs), float(tread)
        self.step_range, self.step_edge = (float(step_range[0]), float(step_range[1])), np.inf
        self.fall_limits = dict(max_pitch=max_pitch, max_roll=max_roll, min_height=min_height)
        if stall_window is not None and not stall_window > 0:
            raise ValueError(f"biped task kwarg 'stall_window' must be > 0 or None, got {stall_window!r}")
        self.step_limit = step_limit
        self.stall = None if stall_window is None else (float(stall_window), float(stall_distance))
        self.heights = None
        self.steps = readings.StepCounter(1)
        self.stall_detector = None if self.stall is None else readings.StallDetector(1, *self.stall)
        self.stalled = False
        super().__init__(random=random)

    @staticmethod
    def _check_steps(step_height, stairs, step_range, tread, other_ground: bool) -> None:
        if not isinstance(stairs, (int, np.integer)) or stairs < 0:
            raise ValueError(f"biped task kwarg 'stairs' must be an integer >= 0, got {stairs!r}")
        if not (np.isfinite(step_height) and abs(step_height) <= MAX_STEP_HEIGHT):
            raise ValueError(f"biped task kwarg 'step_height' must be within ±{MAX_STEP_HEIGHT} m, "
                             f"got {step_height!r}")
        if not stairs:
            if step_height:
                raise ValueError("biped task kwarg 'step_height' needs steps: use the 'steps' task")
            return
        if other_ground:
            raise ValueError("biped 'steps' ground is level between its steps: no max_height or slope_deg")
        lo, hi = step_range
        if not 0.5 <= lo <= hi:
            raise ValueError(f"biped task kwarg 'step_range' must be (low, high) m with 0.5 <= low <= high, "
                             f"got {step_range!r}")
        if not tread >= 0.2:
            raise ValueError(f"biped task kwarg 'tread' must be >= 0.2 m (a foot is 0.26 m long), got {tread!r}")

    def make_terrain(self, model) -> np.ndarray | None:
        """This episode's heights: from ``terrain_seed`` if given, else from the task's RNG."""
        if not self.rough:
            return None
        rng = (self.random if self.terrain_seed is None
               else np.random.RandomState(self.terrain_seed))
        nrow, ncol = model.hfield_nrow[0], model.hfield_ncol[0]
        sx, sy = model.hfield_size[0][:2]
        return terrain.structures(rng, nrow, ncol, sx, sy, self.max_height, self.flat_length,
                                  density=self.density)

    def ground_height(self, x: np.ndarray, edge: np.ndarray | None = None) -> np.ndarray:
        """Height (m) of the ground at world x (any shape): 0 up to ``flat_length``, then the
        slope; on steps, the tread's height, the steps starting at ``edge`` (broadcast with ``x``;
        default: this episode's :attr:`step_edge`)."""
        x = np.asarray(x)
        height = np.tan(np.radians(self.slope_deg)) * np.maximum(x - self.flat_length, 0.0)
        if self.stairs:
            edge = self.step_edge if edge is None else edge
            height = height + self.step_height * np.clip(np.floor((x - edge) / self.tread) + 1, 0, self.stairs)
        return height

    def initialize_episode(self, physics: Physics) -> None:
        self.heights = self.make_terrain(physics.model)
        if self.heights is not None:
            set_terrain(physics, self.heights)
        physics.diverged = False
        with physics.reset_context():
            standing_pose(physics, self.random, self.init_noise)
            if self.stairs:  # drawn after the pose: a seed starts as it does on the walk task
                self.step_edge = float(self.random.uniform(*self.step_range))
                place_steps(physics.model.ptr, self.step_edge, self.step_height, self.stairs, self.tread)
        self.steps.reset()
        if self.stall_detector is not None:
            self.stall_detector.reset()
        self.stalled = False
        super().initialize_episode(physics)

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        obs = collections.OrderedDict(physics.readings())
        obs["time"] = np.array([physics.data.time])
        obs["step_count"] = self.steps.steps.astype(np.float64)
        return obs

    def after_step(self, physics: Physics) -> None:
        time = np.array([physics.data.time])
        self.steps.update(time, physics.foot_forces().reshape(1, 4), physics.foot_positions().reshape(1, 6))
        if self.stall_detector is not None:
            self.stalled |= bool(self.stall_detector.update(time, physics.data.qpos[:1])[0])

    def get_termination(self, physics: Physics):
        if physics.diverged or self.stalled:
            return 0.0
        r = physics.readings()
        ground = self.ground_height(r["pelvis_pos"][0])
        if readings.fallen(r["pelvis_pos"], r["pelvis_rpy"], ground=ground, **self.fall_limits):
            return 0.0
        if self.step_limit is not None and self.steps.steps[0] >= self.step_limit:
            return 1.0  # success: dm_control ends the episode with discount 1 (truncation)
        return None

    def get_reward(self, physics: Physics) -> float:
        if physics.diverged:
            return 0.0
        return float(walking_reward(physics.forward_speed(), physics.pelvis_orientation(), self.v_ref))


def walking_reward(speed, pelvis_rpy, v_ref: float):
    """Upright walking at ``v_ref``: exp(-((v - v_ref) / 0.5)^2) * cos(pitch) * cos(roll).

    A generic RL reward for the task; the paper's own objectives (fitness (5)-(9), reward (14))
    live in :mod:`b4lc_torch.metrics` (``pso_fitness``, ``emrl_return``).
    """
    return (np.exp(-((speed - v_ref) / 0.5) ** 2) * np.cos(pelvis_rpy[..., 1])
            * np.cos(pelvis_rpy[..., 0]))


def standing_pose(physics: Physics, random: np.random.RandomState, noise: float) -> None:
    """Quiet standing with both soles on the ground at x = 0, plus uniform joint-angle noise."""
    model, data = physics.model.ptr, physics.data.ptr
    data.qpos[:] = model.qpos0
    for leg in readings.LEGS:
        for joint, angle in STANDING_POSE.items():
            data.qpos[model.jnt_qposadr[model.joint(f"{joint}_{leg}").id]] = angle
    data.qpos[7:] += random.uniform(-noise, noise, size=model.nq - 7)
    data.qvel[:] = 0.0
    data.qvel[0] = random.uniform(-noise, noise)  # a small push of the pelvis
    # Put the lowest sole corner on the ground (the start is always flat).
    mjbindings.mjlib.mj_kinematics(model, data)
    lowest = min(_sole_bottom(model, data, leg) for leg in readings.LEGS)
    data.qpos[2] -= lowest - 1e-4


def _sole_bottom(model, data, leg: str) -> float:
    g = model.geom(f"foot_{leg}").id
    corners = np.array([[sx, sy, -1.0] for sx in (-1, 1) for sy in (-1, 1)]) * model.geom_size[g]
    return float((data.geom_xpos[g] + corners @ data.geom_xmat[g].reshape(3, 3).T)[:, 2].min())


def _environment(task: Biped, time_limit, environment_kwargs,
                 physics_timestep: float) -> control.Environment:
    if not 0 < physics_timestep <= 0.002:
        raise ValueError(f"physics_timestep must be in (0, 0.002] s, got {physics_timestep}")
    physics = Physics.from_xml_string(*get_model_and_assets(task.rough, task.slope_deg,
                                                            task.flat_length, task.stairs))
    physics.model.opt.timestep = physics_timestep
    kwargs = {"control_timestep": DEFAULT_CONTROL_TIMESTEP, **(environment_kwargs or {})}
    return control.Environment(physics, task, time_limit=time_limit, **kwargs)


@SUITE.add("benchmarking")
def walk(time_limit=DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None,
         physics_timestep=DEFAULT_PHYSICS_TIMESTEP, **task_kwargs):
    """Walk on flat ground at V_ref = 1.2 m/s, starting from standing."""
    if (task_kwargs.get("max_height") or 0) > 0:
        raise ValueError("biped 'walk' is flat ground: use the 'rough' task for max_height > 0")
    if task_kwargs.get("slope_deg"):
        raise ValueError("biped 'walk' is flat ground: use the 'slope' task for slope_deg")
    return _environment(Biped(random=random, **task_kwargs), time_limit, environment_kwargs,
                        physics_timestep)


@SUITE.add("benchmarking")
def rough(time_limit=DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, max_height=0.04,
          physics_timestep=DEFAULT_PHYSICS_TIMESTEP, **task_kwargs):
    """Flat for the first ``flat_length`` m (~5 steps), then structures up to ``max_height`` m."""
    task = Biped(max_height=max_height, rough=True, random=random, **task_kwargs)
    return _environment(task, time_limit, environment_kwargs, physics_timestep)


@SUITE.add("benchmarking")
def slope(time_limit=DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, slope_deg=5.0,
          flat_length=2.0, physics_timestep=DEFAULT_PHYSICS_TIMESTEP, **task_kwargs):
    """Flat for the first ``flat_length`` m (~3 steps), then an incline of ``slope_deg`` degrees
    (> 0 uphill, < 0 downhill): the paper's future work, walking on slopes."""
    if (task_kwargs.get("max_height") or 0) > 0:
        raise ValueError("biped 'slope' has smooth ground: use the 'rough' task for max_height > 0")
    task = Biped(slope_deg=slope_deg, flat_length=flat_length, random=random, **task_kwargs)
    return _environment(task, time_limit, environment_kwargs, physics_timestep)


@SUITE.add("benchmarking")
def steps(time_limit=DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None, step_height=-0.10,
          stairs=1, physics_timestep=DEFAULT_PHYSICS_TIMESTEP, **task_kwargs):
    """Flat ground up to an edge 2.5-3.5 m ahead (drawn per episode, so the feet meet it at
    every point of the stride), then ``stairs`` steps of ``step_height`` m (> 0 up, < 0 down;
    one step by default, a flight of stairs of ``tread`` m treads with ``stairs`` > 1)."""
    if not stairs:
        raise ValueError("biped 'steps' needs stairs >= 1")
    task = Biped(step_height=step_height, stairs=stairs, random=random, **task_kwargs)
    return _environment(task, time_limit, environment_kwargs, physics_timestep)
