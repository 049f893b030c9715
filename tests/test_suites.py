"""Tests of the dm_control-style ``biped`` suite: model, tasks, terrain, falls, step counting."""

import mujoco
import numpy as np
import pytest
from dm_control.rl import control

import suites
from suites import biped, readings, terrain

ZERO = np.zeros(21)


@pytest.fixture(scope="module")
def walk_env():
    env = suites.load("biped", "walk", task_kwargs={"random": 0})
    env.reset()
    return env


def all_finite(observation) -> bool:
    return all(np.all(np.isfinite(v)) for v in observation.values())


# -- model --------------------------------------------------------------------------------------

def test_model_dimensions(walk_env):
    model = walk_env.physics.model.ptr
    assert model.nu == 21
    types = list(model.jnt_type)
    assert types.count(mujoco.mjtJoint.mjJNT_HINGE) == 21
    assert types.count(mujoco.mjtJoint.mjJNT_FREE) == 1 and types[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.njnt == 22 and model.nq == 7 + 21 and model.nv == 6 + 21
    # Actuator order == joint order == readings.JOINTS (qpos[7:] is actuator order).
    assert [model.actuator(i).name for i in range(model.nu)] == list(readings.JOINTS)
    assert [model.joint(int(j)).name for j in model.actuator_trnid[:, 0]] == list(readings.JOINTS)
    assert list(model.jnt_qposadr[model.actuator_trnid[:, 0]]) == list(range(7, 28))


def test_total_mass(walk_env):
    assert float(np.sum(walk_env.physics.model.body_mass)) == pytest.approx(75.0, abs=1.5)


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_standing_height(noise):
    env = suites.load("biped", "walk", task_kwargs={"random": 3, "init_noise": noise})
    env.reset()  # runs the task's initialize_episode (standing pose, soles on the ground)
    model, data = env.physics.model.ptr, env.physics.data.ptr
    head = model.geom("head").id
    top = data.geom_xpos[head][2] + model.geom_size[head][0]
    sole = min(biped._sole_bottom(model, data, leg) for leg in readings.LEGS)
    assert 0.0 < sole < 1e-3  # standing on the floor, not in it
    assert top - sole == pytest.approx(1.80, abs=0.02)


def test_actuator_torque_limits(walk_env):
    model = walk_env.physics.model.ptr
    assert np.all(model.actuator_ctrllimited)
    assert np.all(model.actuator_gear[:, 0] == 1.0)
    limits = {model.actuator(i).name: model.actuator_ctrlrange[i] for i in range(model.nu)}
    for leg in readings.LEGS:
        np.testing.assert_array_equal(limits[f"hip_y_{leg}"], [-300, 300])
        np.testing.assert_array_equal(limits[f"ankle_y_{leg}"], [-200, 200])
        for joint in ("hip_y", "knee", "ankle_y", "hip_x"):
            assert limits[f"{joint}_{leg}"][1] > 100
    for low, high in limits.values():
        assert low == -high and high > 0


# -- tasks --------------------------------------------------------------------------------------

@pytest.mark.parametrize("task", ["walk", "rough"])
def test_load_reset_step(task):
    env = suites.load("biped", task, task_kwargs={"random": 1})
    assert isinstance(env, control.Environment)
    assert isinstance(env.physics, biped.Physics)
    ts = env.reset()
    assert ts.first() and all_finite(ts.observation)
    assert set(ts.observation) >= {"joint_pos", "pelvis_rpy", "com", "xcom", "foot_force", "time"}
    spec = env.action_spec()
    assert spec.shape == (21,)
    for _ in range(20):
        ts = env.step(0.05 * spec.maximum * np.sin(np.arange(21)))
        assert all_finite(ts.observation) and np.isfinite(ts.reward)
    assert ts.mid()
    assert ts.observation["time"][0] == pytest.approx(20 * biped.DEFAULT_CONTROL_TIMESTEP)


def test_bad_task_kwargs():
    with pytest.raises(ValueError, match="max_height"):
        suites.load("biped", "rough", task_kwargs={"max_height": -0.01})
    with pytest.raises(ValueError, match="max_height"):
        terrain.structures(np.random.RandomState(0), 5, 5, 1.0, 1.0, -0.01, 0.5)
    with pytest.raises(ValueError, match="rough"):
        suites.load("biped", "walk", task_kwargs={"max_height": 0.02})
    with pytest.raises(ValueError, match="'run'"):
        suites.load("biped", "run")
    with pytest.raises(ValueError, match="'cheetah'"):
        suites.load("cheetah", "walk")
    with pytest.raises(ValueError, match="v_ref"):
        suites.load("biped", "walk", task_kwargs={"v_ref": float("nan")})
    with pytest.raises(ValueError, match="step_limit"):
        suites.load("biped", "walk", task_kwargs={"step_limit": 0})
    with pytest.raises(ValueError, match="density"):
        suites.load("biped", "rough", task_kwargs={"density": -1.0})


# -- terrain ------------------------------------------------------------------------------------

def _grid_x(model):
    sx = model.hfield_size[0][0]
    return np.linspace(-1.0, 2 * sx - 1.0, model.hfield_ncol[0])


@pytest.mark.parametrize("max_height", [0.02, 0.04])
@pytest.mark.parametrize("seed", [0, 1, 7])
def test_terrain_structures(seed, max_height):
    nrow, ncol, sx, sy, flat = 81, 1201, 15.0, 2.0, 3.5
    h = terrain.structures(np.random.RandomState(seed), nrow, ncol, sx, sy, max_height, flat)
    assert h.shape == (nrow, ncol)
    assert h.min() == 0.0 and h.max() <= max_height
    x = np.linspace(-1.0, 2 * sx - 1.0, ncol)
    assert np.all(h[:, x < flat] == 0.0)  # exactly flat start
    rough = h[:, x > flat]
    assert rough.max() >= 0.3 * max_height and np.count_nonzero(rough) > 0.05 * rough.size
    assert np.all(terrain.structures(np.random.RandomState(seed), nrow, ncol, sx, sy, 0.0, flat) == 0)


@pytest.mark.parametrize("max_height", [0.02, 0.04])
@pytest.mark.parametrize("seed", [0, 5])
def test_model_hfield_matches_terrain(seed, max_height):
    env = suites.load("biped", "rough", task_kwargs={"random": seed, "max_height": max_height})
    env.reset()
    model, data = env.physics.model.ptr, env.physics.data.ptr
    nrow, ncol = model.hfield_nrow[0], model.hfield_ncol[0]
    # Surface above the floor: the patch sits PATCH_DEPTH under it, flat cells stay below.
    patch_z = model.geom_pos[model.geom("terrain").id][2]
    actual = np.maximum(model.hfield_data.reshape(nrow, ncol) * model.hfield_size[0][2] + patch_z, 0.0)
    heights = env.task.heights
    np.testing.assert_allclose(actual, heights, rtol=1e-6, atol=1e-7)
    assert actual.max() <= max_height + 1e-7
    x = _grid_x(model)
    assert np.all(actual[:, x < env.task.flat_length] == 0.0)
    assert actual[:, x > env.task.flat_length].max() > 0.0
    # The patch collides just under the floor, and MuJoCo sees the same heights (rows along y).
    assert model.geom_contype[model.geom("terrain").id] and model.geom_contype[model.geom("floor").id]
    assert patch_z == -biped.PATCH_DEPTH
    i, j = np.unravel_index(np.argmax(heights), heights.shape)
    y = np.linspace(-model.hfield_size[0][1], model.hfield_size[0][1], nrow)[i]
    geom = np.zeros(1, np.int32)
    dist = mujoco.mj_ray(model, data, np.array([x[j], y, 1.0]), np.array([0.0, 0.0, -1.0]),
                         None, 1, -1, geom)
    assert geom[0] == model.geom("terrain").id
    assert 1.0 - dist == pytest.approx(heights.max(), abs=1e-5)


def test_terrain_density_task_kwarg():
    # More structures per m² cover more of the rough ground; 0 leaves it flat.
    cover = {d: np.count_nonzero(_heights(random=3, density=d)[1]) for d in (0.0, 1.2, 4.0)}
    assert cover[0.0] == 0 and 0 < cover[1.2] < cover[4.0]


def _heights(**task_kwargs):
    env = suites.load("biped", "rough", task_kwargs=task_kwargs)
    env.reset()
    return env, env.task.heights.copy()


def test_terrain_reproducible():
    _, a = _heights(random=3)
    _, b = _heights(random=3)
    _, c = _heights(random=4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # terrain_seed fixes the ground whatever the task RNG, and for every episode.
    env, d = _heights(random=1, terrain_seed=9)
    _, e = _heights(random=2, terrain_seed=9)
    _, f = _heights(random=1, terrain_seed=10)
    np.testing.assert_array_equal(d, e)
    assert not np.array_equal(d, f)
    env.reset()
    np.testing.assert_array_equal(env.task.heights, d)
    # Without terrain_seed, each episode draws new ground from the task RNG.
    env, g = _heights(random=3)
    env.reset()
    assert not np.array_equal(env.task.heights, g)


def test_walk_is_flat():
    env = suites.load("biped", "walk", task_kwargs={"random": 0})
    env.reset()
    model = env.physics.model.ptr
    assert env.task.heights is None
    assert model.geom_contype[model.geom("floor").id] == 1
    assert model.geom_contype[model.geom("terrain").id] == 0
    assert model.geom_pos[model.geom("terrain").id][2] < -1.0


def _ground_below(env, x: float, y: float = 0.3) -> tuple[float, str]:
    """Height of the first ground geom under (x, y), found by a ray from 10 m up, and its name."""
    model, data = env.physics.model.ptr, env.physics.data.ptr
    geom = np.zeros(1, np.int32)
    dist = mujoco.mj_ray(model, data, np.array([x, y, 10.0]), np.array([0.0, 0.0, -1.0]),
                         None, 1, -1, geom)
    return 10.0 - dist, model.geom(int(geom[0])).name


@pytest.mark.parametrize("slope_deg", [5.0, -10.0])
def test_slope_ground(slope_deg):
    env = suites.load("biped", "slope", task_kwargs={"random": 0, "slope_deg": slope_deg})
    ts = env.reset()
    rise = np.tan(np.radians(slope_deg))
    # Flat start of 2 m where the robot stands, then the incline (same as ground_height).
    for x in (-1.0, 0.0, 1.99):
        assert _ground_below(env, x) == (pytest.approx(0.0, abs=1e-9), "floor")
    for x in (2.01, 3.0, 10.0, 25.0):
        height, name = _ground_below(env, x)
        assert name == "slope" and height == pytest.approx(rise * (x - 2.0), abs=1e-9)
        assert env.task.ground_height(x) == pytest.approx(height, abs=1e-9)
    assert 0.0 < min(biped._sole_bottom(env.physics.model.ptr, env.physics.data.ptr, leg)
                     for leg in readings.LEGS) < 1e-3
    assert ts.observation["pelvis_pos"][2] > 0.9
    with pytest.raises(ValueError, match="slope_deg"):
        suites.load("biped", "slope", task_kwargs={"slope_deg": 45.0})
    with pytest.raises(ValueError, match="rough"):
        suites.load("biped", "slope", task_kwargs={"max_height": 0.02})
    for task in ("walk", "rough"):
        with pytest.raises(ValueError, match="'slope' task"):
            suites.load("biped", task, task_kwargs={"slope_deg": 5.0})


def test_slope_is_seeded():
    def first(seed):
        env = suites.load("biped", "slope", task_kwargs={"random": seed, "slope_deg": 8.0})
        return env.reset().observation["joint_pos"]
    np.testing.assert_array_equal(first(3), first(3))
    assert not np.array_equal(first(3), first(4))


@pytest.mark.parametrize("slope_deg,height,falls", [(10.0, 0.9, False), (-10.0, 0.9, False),
                                                     (-10.0, 0.5, True), (10.0, 0.5, True)])
def test_slope_fall_uses_local_ground(slope_deg, height, falls):
    """A pelvis ``height`` m above the slope at x = 10 m: the fall test measures from the slope,
    not from z = 0 (at 10 deg the ground there is 1.41 m above or below the start)."""
    env = suites.load("biped", "slope", task_kwargs={"random": 0, "slope_deg": slope_deg})
    env.reset()
    env.physics.data.qpos[0] = 10.0
    env.physics.data.qpos[2] = env.task.ground_height(10.0) + height
    assert (env.task.get_termination(env.physics) == 0.0) is falls


@pytest.mark.parametrize("step_height,stairs", [(-0.10, 1), (0.05, 1), (0.12, 3), (-0.08, 3)])
def test_steps_ground(step_height, stairs):
    """Flat up to the episode's edge, then ``stairs`` treads of 0.3 m, each ``step_height`` lower
    or higher, the last one going on; ground_height agrees with a ray everywhere."""
    env = suites.load("biped", "steps", task_kwargs={"random": 0, "step_height": step_height,
                                                     "stairs": stairs})
    ts = env.reset()
    edge = env.task.step_edge
    assert 2.5 <= edge <= 3.5
    for x in (-1.0, 0.0, edge - 0.01):
        assert _ground_below(env, x) == (pytest.approx(0.0, abs=1e-9), "floor")
    for k in range(1, stairs + 1):
        x = edge + (k - 0.5) * 0.3
        assert _ground_below(env, x) == (pytest.approx(k * step_height, abs=1e-9), f"step_{k}")
    for x in (edge + stairs * 0.3 + 0.01, edge + 20.0):
        height, name = _ground_below(env, x)
        assert (height, name) == (pytest.approx(stairs * step_height, abs=1e-9), f"step_{stairs}")
    for x in np.linspace(-1.0, edge + 3.0, 41):
        assert env.task.ground_height(x) == pytest.approx(_ground_below(env, x)[0], abs=1e-9)
    assert ts.observation["pelvis_pos"][2] > 0.9


def test_steps_edge_is_seeded_and_the_start_is_the_walk_tasks():
    def start(seed, task="steps"):
        env = suites.load("biped", task, task_kwargs={"random": seed})
        return env.reset().observation["joint_pos"], getattr(env.task, "step_edge")
    (pose_a, edge_a), (pose_b, edge_b) = start(3), start(3)
    assert edge_a == edge_b and np.array_equal(pose_a, pose_b)
    assert start(4)[1] != edge_a
    np.testing.assert_array_equal(start(3, "walk")[0], pose_a)


def test_a_foot_lands_on_the_lower_tread():
    """A step down is a drop: a body released above the lower tread comes to rest on it."""
    env = suites.load("biped", "steps", task_kwargs={"random": 0, "step_height": -0.2})
    env.reset()
    physics = env.physics
    physics.data.qpos[0] = env.task.step_edge + 1.0
    physics.data.qpos[2] += 0.05  # pelvis lifted 5 cm: the robot drops 25 cm onto the tread
    for _ in range(600):
        physics.step()
    lowest = min(biped._sole_bottom(physics.model.ptr, physics.data.ptr, leg) for leg in readings.LEGS)
    assert lowest == pytest.approx(-0.2, abs=0.01)


@pytest.mark.parametrize("kwargs,match", [
    ({"step_height": 0.5}, "step_height"), ({"stairs": 0}, "stairs"), ({"stairs": 1.5}, "stairs"),
    ({"step_range": (0.2, 1.0)}, "step_range"), ({"step_range": (3.0, 2.0)}, "step_range"),
    ({"tread": 0.1}, "tread"), ({"slope_deg": 5.0}, "level"), ({"max_height": 0.04}, "level")])
def test_steps_bad_kwargs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        suites.load("biped", "steps", task_kwargs=kwargs)


def test_step_height_needs_the_steps_task():
    with pytest.raises(ValueError, match="'steps' task"):
        suites.load("biped", "walk", task_kwargs={"step_height": 0.05})


@pytest.mark.parametrize("step_height,height,falls", [(-0.2, 0.7, False), (-0.2, 0.55, True),
                                                       (0.2, 0.7, False), (0.2, 0.55, True)])
def test_steps_fall_uses_the_tread_under_the_pelvis(step_height, height, falls):
    env = suites.load("biped", "steps", task_kwargs={"random": 0, "step_height": step_height})
    env.reset()
    x = env.task.step_edge + 1.0
    env.physics.data.qpos[0], env.physics.data.qpos[2] = x, step_height + height
    assert (env.task.get_termination(env.physics) == 0.0) is falls


# -- falls and divergence -----------------------------------------------------------------------

def test_fallen_synthetic():
    limits = dict(max_pitch=0.8, max_roll=0.6, min_height=0.6)
    pos = np.array([[0, 0, 0.9], [0, 0, 0.9], [0, 0, 0.9], [0, 0, 0.5], [0, 0, 0.9], [0, 0, 0.9]])
    rpy = np.array([[0, 0, 3.0], [0, 0.9, 0], [0.7, 0, 0], [0, 0, 0], [0, -0.85, 0], [-0.5, 0.7, 0]])
    np.testing.assert_array_equal(readings.fallen(pos, rpy, **limits),
                                  [False, True, True, True, True, False])
    # Any leading batch shape.
    assert readings.fallen(pos.reshape(2, 3, 3), rpy.reshape(2, 3, 3), **limits).shape == (2, 3)


def test_quat_to_rpy_pitch_sign():
    pitch = 0.3
    quat = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])  # about +y
    np.testing.assert_allclose(readings.quat_to_rpy(quat), [0.0, pitch, 0.0], atol=1e-12)


def _pitch_quat(pitch):
    return np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])


@pytest.mark.parametrize("pitch", [1.2, -1.2])
def test_tilted_robot_terminates(pitch):
    env = suites.load("biped", "walk", task_kwargs={"random": 0})
    env.reset()
    ts = env.step(ZERO)
    assert ts.mid() and ts.discount == 1.0
    env.physics.data.qpos[3:7] = _pitch_quat(pitch)
    env.physics.data.qpos[2] = 1.2  # high enough not to be pushed out of the floor
    ts = env.step(ZERO)
    assert ts.last() and ts.discount == 0.0  # termination, not truncation


def test_zero_torque_falls():
    env = suites.load("biped", "walk", task_kwargs={"random": 0})
    ts = env.reset()
    for _ in range(1500):  # 3 s
        ts = env.step(ZERO)
        if ts.last():
            break
    assert ts.last() and ts.discount == 0.0
    assert ts.observation["time"][0] < 3.0
    assert readings.fallen(ts.observation["pelvis_pos"], ts.observation["pelvis_rpy"],
                           **env.task.fall_limits)


def test_time_limit_truncates():
    env = suites.load("biped", "walk", task_kwargs={"random": 0, "time_limit": 0.01})
    env.reset()
    steps = [env.step(ZERO) for _ in range(5)]
    assert [ts.last() for ts in steps] == [False] * 4 + [True]
    assert steps[-1].discount == 1.0


@pytest.mark.parametrize("value", [1e10, 1e11, np.nan, np.inf])
def test_diverging_physics_ends_episode(value):
    env = suites.load("biped", "walk", task_kwargs={"random": 0})
    env.reset()
    env.step(ZERO)
    env.physics.data.qvel[:] = value
    ts = env.step(ZERO)  # must not raise PhysicsError
    assert ts.last() and ts.discount == 0.0 and ts.reward == 0.0
    assert all_finite(ts.observation)
    ts = env.step(ZERO)  # the next step starts a new episode
    assert ts.first() and all_finite(ts.observation) and not env.physics.diverged


def test_diverging_qpos_ends_episode():
    env = suites.load("biped", "walk", task_kwargs={"random": 0})
    env.reset()
    env.physics.data.qpos[7] = np.nan
    ts = env.step(ZERO)
    assert ts.last() and ts.discount == 0.0


# -- step counting ------------------------------------------------------------------------------

def _contact_sequence():
    """[T] times, [T, 4] foot forces, [T, 6] foot positions of one robot: a scripted gait."""
    dt, on, off = 0.01, 400.0, 0.0
    times, forces, positions = [], [], []
    left_x, right_x = 0.0, 0.0

    def add(n, left_on, right_on):
        for _ in range(n):
            times.append(len(times) * dt)
            forces.append([on if left_on else off] * 2 + [on if right_on else off] * 2)
            positions.append([left_x, 0.1, 0.0, right_x, -0.1, 0.0])

    add(10, True, True)      # double support
    add(20, False, True)     # left flight 0.2 s
    left_x = 0.5
    add(10, True, True)      # left lands ahead: step 1
    add(20, True, False)     # right flight
    right_x = 0.2
    add(10, True, True)      # right lands BEHIND the left foot: not a step
    add(5, True, False)      # right flight of 0.05 s < min_flight
    right_x = 0.9
    add(10, True, True)      # lands ahead, but flight too short: not a step
    add(20, True, False)     # right flight 0.2 s
    right_x = 1.2
    add(10, True, True)      # lands ahead: step 2
    return np.array(times), np.array(forces), np.array(positions)


def test_step_counter_synthetic():
    times, forces, positions = _contact_sequence()
    counter = readings.StepCounter(2)
    strikes = []
    for t, f, p in zip(times, forces, positions):
        # Robot 0 follows the gait; robot 1 stands in double support all along.
        both_on = np.full(4, 400.0)
        strikes.append(counter.update(np.array([t, t]), np.stack([f, both_on]),
                                      np.stack([p, np.zeros(6)])))
    strikes = np.array(strikes)  # [T, B, 2]
    np.testing.assert_array_equal(counter.steps, [2, 0])
    assert strikes[:, 0].sum(0).tolist() == [1, 1]  # one left, one right heel strike
    assert strikes[30, 0, 0] and strikes[:, 0, 0].sum() == 1  # left touchdown at the 31st sample
    assert strikes[:, 1].sum() == 0
    counter.reset(np.array([True, False]))
    np.testing.assert_array_equal(counter.steps, [0, 0])


def test_step_counter_force_threshold():
    counter = readings.StepCounter(1, contact_force=50.0, min_flight=0.08)
    pos = np.array([[0.5, 0.1, 0, 0.0, -0.1, 0]])
    counter.update(np.array([0.0]), np.array([[0.0, 0.0, 400.0, 400.0]]), pos)
    # Touchdown with 2 x 20 N < 50 N is still flight; 2 x 30 N counts.
    counter.update(np.array([0.2]), np.array([[20.0, 20.0, 400.0, 400.0]]), pos)
    assert counter.steps[0] == 0
    counter.update(np.array([0.3]), np.array([[30.0, 30.0, 400.0, 400.0]]), pos)
    assert counter.steps[0] == 1
