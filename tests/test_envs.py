"""Tests of the batched TorchRL biped env (``b4lc_torch.envs.BipedEnv`` / ``make_env``)."""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs, step_mdp

import suites
from b4lc_torch.envs import OBS_DIMS, BipedEnv, make_env
from suites import biped


def zero_action(env):
    return torch.zeros(*env.batch_size, 21)


def step(env, td, action=None):
    """One env step; returns (the "next" tensordict, the tensordict for the following step)."""
    td.set("action", zero_action(env) if action is None else action)
    td = env.step(td)
    return td["next"], step_mdp(td)


def pitch_quat(pitch):
    return np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])


@pytest.fixture
def env3():
    env = make_env("walk", num_envs=3, seed=0)
    yield env
    env.close()


# -- specs --------------------------------------------------------------------------------------

@pytest.mark.parametrize("task,num_envs", [("walk", 1), ("walk", 8), ("rough", 2)])
def test_check_env_specs(task, num_envs):
    env = make_env(task, num_envs=num_envs, seed=1)
    assert isinstance(env, BipedEnv) and env.batch_size == torch.Size([num_envs])
    check_env_specs(env)
    td = env.reset()
    for key, dim in OBS_DIMS.items():
        assert td[key].shape == (num_envs, dim) and td[key].dtype == torch.float32
    assert env.action_spec.shape == (num_envs, 21)
    assert torch.all(env.action_spec.space.high[0, [2, 8]] == 300.0)  # hip_y
    env.close()


def test_bad_constructor_args():
    for control_timestep in (0.0015, 0.0, -0.002, 0.0005):
        with pytest.raises(ValueError, match="[Cc]ontrol.timestep"):
            make_env("walk", 1, control_timestep=control_timestep)
    with pytest.raises(ValueError, match="num_envs"):
        make_env("walk", 0)
    with pytest.raises(ValueError, match="time_limit"):
        make_env("walk", 1, time_limit=0.0)
    with pytest.raises(ValueError, match="max_height"):
        make_env("rough", 1, max_height=-0.02)
    with pytest.raises(ValueError, match="'jump'"):
        make_env("jump", 1)


def test_per_robot_terrain_seeds():
    """terrain_seed may name one terrain per robot: equal seeds, equal ground."""
    env = make_env("rough", 3, seed=0, terrain_seed=torch.tensor([5, 5, 9]))
    env.reset()
    heights = [env.physics[i].model.hfield_data.copy() for i in range(3)]
    env.close()
    assert np.array_equal(heights[0], heights[1]) and not np.array_equal(heights[0], heights[2])
    single = make_env("rough", 1, seed=7, terrain_seed=9)
    single.reset()
    assert np.array_equal(single.physics[0].model.hfield_data, heights[2])
    single.close()
    with pytest.raises(ValueError, match="terrain_seed: 2 seeds for 3 robots"):
        make_env("rough", 3, terrain_seed=[1, 2])


def test_control_timestep_sets_substeps():
    env = make_env("walk", 2, control_timestep=0.004)
    assert env.n_substeps == 4
    td = env.reset()
    nxt, _ = step(env, td)
    torch.testing.assert_close(nxt["time"], torch.full((2, 1), 0.004))
    env.close()


# -- physics handles, time, resets --------------------------------------------------------------

def test_physics_handles(env3):
    td = env3.reset()
    assert len(env3.physics) == 3
    assert all(isinstance(p, biped.Physics) for p in env3.physics)
    assert len({id(p.data.ptr) for p in env3.physics}) == 3
    env3.physics[1].data.qvel[0] = 2.0  # push robot 1 forward
    for _ in range(3):
        nxt, td = step(env3, td)
    for i, physics in enumerate(env3.physics):
        np.testing.assert_allclose(nxt["joint_pos"][i].numpy(), physics.data.qpos[7:], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(nxt["pelvis_pos"][i].numpy(), physics.data.qpos[:3], rtol=1e-6, atol=1e-6)
        assert nxt["time"][i, 0].item() == pytest.approx(physics.data.time)
    assert nxt["pelvis_vel"][1, 0] > 1.0 > nxt["pelvis_vel"][0, 0].abs()
    assert nxt["pelvis_vel"][2, 0].abs() < 1.0


def test_time_counts_from_episode_start(env3):
    td = env3.reset()
    assert torch.all(td["time"] == 0)
    for k in range(1, 6):
        nxt, td = step(env3, td)
        torch.testing.assert_close(nxt["time"], torch.full((3, 1), k * 0.002))
    td.set("_reset", torch.tensor([[True], [False], [False]]))
    td = env3.reset(td)
    torch.testing.assert_close(td["time"][:, 0], torch.tensor([0.0, 0.01, 0.01]))
    nxt, td = step(env3, td)
    torch.testing.assert_close(nxt["time"][:, 0], torch.tensor([0.002, 0.012, 0.012]))


def test_partial_reset(env3):
    td = env3.reset()
    for _ in range(10):
        nxt, td = step(env3, td)
    before_qpos = [p.data.qpos.copy() for p in env3.physics]
    before_obs = nxt.exclude("reward", "done", "terminated", "truncated").clone()
    td.set("_reset", torch.tensor([[True], [False], [True]]))
    out = env3.reset(td)
    # Robot 1 keeps its state and time, robots 0 and 2 start anew.
    np.testing.assert_array_equal(env3.physics[1].data.qpos, before_qpos[1])
    assert env3.physics[1].data.time == pytest.approx(0.02)
    for key in OBS_DIMS:
        assert torch.equal(out[key][1], before_obs[key][1]), key
    for i in (0, 2):
        assert env3.physics[i].data.time == 0.0
        assert not np.array_equal(env3.physics[i].data.qpos, before_qpos[i])
        assert out["time"][i, 0] == 0.0
        assert out["step_count"][i, 0] == 0.0
    assert not out["done"].any()
    nxt, _ = step(env3, out)
    assert torch.isfinite(nxt["joint_pos"]).all() and not nxt["done"].any()


def test_reset_leaves_the_last_step_outputs_alone():
    """A (partial) reset restarts robots without rewriting the done flags a step returned."""
    env = make_env("walk", 2, seed=0)
    td = env.reset()
    for _ in range(600):  # zero torques: a robot falls within ~0.7 s
        nxt, td = step(env, td)
        if nxt["done"].any():
            break
    flags = {k: nxt[k].clone() for k in ("terminated", "truncated", "done")}
    assert flags["terminated"].any()
    td.set("_reset", nxt["done"].clone())
    env.reset(td)
    for key, value in flags.items():
        assert torch.equal(nxt[key], value), key
    env.close()


def test_time_limit_truncates():
    env = make_env("walk", 2, time_limit=0.01)
    td = env.reset()
    flags = []
    for _ in range(5):
        nxt, td = step(env, td)
        flags.append((nxt["truncated"].all().item(), nxt["terminated"].any().item()))
    assert flags == [(False, False)] * 4 + [(True, False)]
    assert nxt["done"].all()
    env.close()


# -- determinism --------------------------------------------------------------------------------

def _run(seed, steps=100, num_envs=2):
    env = make_env("rough", num_envs=num_envs, seed=seed)
    high = env.action_spec.space.high
    gen = torch.Generator().manual_seed(1234)
    td = env.reset()
    terrains = [t.heights.copy() for t in env.tasks]  # this episode's ground of each robot
    first = td.select(*OBS_DIMS).clone()
    trajectory = []
    for _ in range(steps):
        action = 0.05 * high * (2 * torch.rand(num_envs, 21, generator=gen) - 1)
        nxt, td = step(env, td, action)
        trajectory.append(nxt.clone())
    env.close()
    return terrains, first, torch.stack(trajectory)


def test_same_seed_bit_identical():
    terrain_a, first_a, traj_a = _run(seed=5)
    terrain_b, first_b, traj_b = _run(seed=5)
    assert (first_a == first_b).all()
    for a, b in zip(terrain_a, terrain_b):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(terrain_a[0], terrain_a[1])  # robot i is seeded with seed + i
    for key in (*OBS_DIMS, "reward", "done"):
        assert torch.equal(traj_a[key], traj_b[key]), key
    assert traj_a["joint_vel"].abs().max() > 0  # it actually moved
    terrain_c, first_c, traj_c = _run(seed=6)
    assert not torch.equal(first_a["joint_pos"], first_c["joint_pos"])
    assert not np.array_equal(terrain_a[0], terrain_c[0])
    assert not torch.equal(traj_a["joint_pos"], traj_c["joint_pos"])


def test_matches_suite_env():
    """The batched env steps each robot like ``suites.load`` does (same seed, actions); only the
    solver's warm start differs (rounding-level differences)."""
    env = make_env("walk", num_envs=2, seed=4)
    suite_env = suites.load("biped", "walk", task_kwargs={"random": 5})  # robot 1: seed + 1
    td, ts = env.reset(), suite_env.reset()
    gen = torch.Generator().manual_seed(0)
    for _ in range(30):
        action = 10.0 * (2 * torch.rand(2, 21, generator=gen) - 1)
        nxt, td = step(env, td, action)
        ts = suite_env.step(action[1].double().numpy())
    np.testing.assert_allclose(env.physics[1].data.qpos, suite_env.physics.data.qpos, rtol=0, atol=1e-9)
    for key in ("joint_pos", "joint_vel", "pelvis_pos", "pelvis_rpy", "time"):
        np.testing.assert_allclose(nxt[key][1].numpy(), ts.observation[key], rtol=1e-5, atol=1e-6)
    env.close()


def test_sensor_readings_lag_one_physics_step():
    """Sensor readings describe the state one physics step (1 ms) before the step's end: at 2 ms
    control they equal a 1 ms suite env's readings after 2k - 1 physics steps. (Contact forces
    are acceleration-stage sensors, which dm_control reports one physics step late as well: they
    match its reading after 2k steps.)"""
    env = make_env("walk", num_envs=1, seed=4)
    suite_env = suites.load("biped", "walk", task_kwargs={"random": 4},
                            environment_kwargs={"control_timestep": 0.001})
    td, _ = env.reset(), suite_env.reset()
    for _ in range(30):
        nxt, td = step(env, td, torch.full((1, 21), 5.0))
        ts = suite_env.step(np.full(21, 5.0))
        lagged = dict(ts.observation)
        ts = suite_env.step(np.full(21, 5.0))
    for key in ("com", "com_vel", "foot_pos", "torso_rpy", "pelvis_angvel"):
        np.testing.assert_allclose(nxt[key][0].numpy(), lagged[key], rtol=1e-4, atol=1e-4,
                                   err_msg=key)
    np.testing.assert_allclose(nxt["foot_force"][0].numpy(), ts.observation["foot_force"], rtol=1e-3)
    np.testing.assert_allclose(nxt["joint_pos"][0].numpy(), ts.observation["joint_pos"], rtol=1e-5,
                               atol=1e-6)
    env.close()


# -- falls and divergence -----------------------------------------------------------------------

def test_tilted_robot_terminates(env3):
    td = env3.reset()
    env3.physics[2].data.qpos[3:7] = pitch_quat(1.2)
    env3.physics[2].data.qpos[2] = 1.2
    nxt, _ = step(env3, td)
    assert nxt["terminated"][:, 0].tolist() == [False, False, True]
    assert nxt["done"][:, 0].tolist() == [False, False, True]
    assert not nxt["truncated"].any()


def test_zero_torque_falls():
    env = make_env("walk", num_envs=2, seed=0)
    td = env.reset()
    fell = torch.zeros(2, dtype=torch.bool)
    for _ in range(1500):  # 3 s
        nxt, td = step(env, td)
        fell |= nxt["terminated"][:, 0]
        if fell.all():
            break
    assert fell.all() and not nxt["truncated"].any()
    assert nxt["time"].max() < 3.0
    env.close()


@pytest.mark.parametrize("value", [
    1e10,  # finite but huge: MuJoCo warns mjWARN_BADQACC
    np.nan,  # mjWARN_BADQVEL: MuJoCo resets that MjData to qpos0
    1e11,
])
def test_diverging_physics_terminates_only_that_env(env3, value):
    td = env3.reset()
    nxt, td = step(env3, td)
    env3.physics[1].data.qvel[:] = value
    nxt, td = step(env3, td)  # no exception
    assert nxt["terminated"][:, 0].tolist() == [False, True, False]
    assert nxt["done"][:, 0].tolist() == [False, True, False]
    assert nxt["reward"][1, 0] == 0.0
    for key in OBS_DIMS:
        assert torch.isfinite(nxt[key]).all(), key
    assert env3.physics[1].diverged and not env3.physics[0].diverged
    # A reset of that env clears the divergence.
    td.set("_reset", torch.tensor([[False], [True], [False]]))
    td = env3.reset(td)
    nxt, _ = step(env3, td)
    assert not nxt["terminated"].any()


# -- ended episodes, stalls -----------------------------------------------------------------------

def test_ended_robot_is_frozen_until_reset(env3):
    td = env3.reset()
    env3.physics[2].data.qpos[3:7] = pitch_quat(1.2)  # robot 2 falls at once
    nxt, td = step(env3, td)
    frozen = nxt[2].clone()
    for _ in range(5):
        nxt, td = step(env3, td)
        assert nxt["terminated"][:, 0].tolist() == [False, False, True]
        assert nxt["reward"][2, 0] == 0.0
        for key in ("joint_pos", "pelvis_pos", "time"):
            assert torch.equal(nxt[key][2], frozen[key]), key
    assert (nxt["time"][:2] > frozen["time"]).all()  # the others walk on
    td.set("_reset", torch.tensor([[False], [False], [True]]))
    td = env3.reset(td)
    nxt, _ = step(env3, td)
    assert not nxt["done"].any() and nxt["time"][2, 0] == pytest.approx(0.002)


def test_stall_detector():
    from suites.readings import StallDetector
    det = StallDetector(2, window=2.0, distance=0.2)
    flags = [det.update(np.array([t, t]), np.array([0.0, 0.15 * t])) for t in np.arange(0, 4.01, 0.5)]
    stalled = np.array(flags)
    assert stalled[:, 0].tolist() == [False, False, False, False, True, False, False, False, True]
    assert not stalled[:, 1].any()  # 0.3 m per 2 s
    det.reset(np.array([True, False]))
    assert not det.update(np.array([4.5, 4.5]), np.array([0.0, 0.7]))[0]


def test_standing_robot_stalls():
    """A robot held upright that does not walk ends its episode as a failure after one window."""
    env = make_env("walk", num_envs=1, seed=0, stall_window=0.5)
    td = env.reset()
    for k in range(300):
        env.physics[0].data.qpos[:7] = [0, 0, 0.95, 1, 0, 0, 0]  # hold the pelvis up
        env.physics[0].data.qvel[:6] = 0
        nxt, td = step(env, td)
        if nxt["done"].any():
            break
    assert nxt["terminated"].all() and nxt["time"][0, 0] == pytest.approx(0.5, abs=0.003)
    env.close()
    with pytest.raises(ValueError, match="stall_window"):
        make_env("walk", num_envs=1, stall_window=0.0)


# -- applied forces and pushes --------------------------------------------------------------------

def _lift(physics):
    """Lifts the robot 1 m into the air: no contacts, so only the applied force changes its
    horizontal momentum."""
    physics.data.qpos[2] += 1.0


def _mass(physics) -> float:
    return float(physics.model.body_subtreemass[0])


# The integrator conserves the momentum of the swinging, free-falling limbs to ~0.2 % of a push.
RTOL_MOMENTUM = 5e-3


@pytest.mark.parametrize("field", ["xfrc_applied", "qfrc_applied"])
def test_applied_force_changes_com_velocity(field):
    """F written into robot 1's ``Physics`` for Δt = 0.1 s changes its CoM velocity by F Δt / m,
    then stays applied until cleared; robot 0 (no force) keeps its velocity."""
    force, steps = 1000.0, 50
    env = make_env("walk", num_envs=2, seed=0)
    td = env.reset()
    for physics in env.physics:
        _lift(physics)
    nxt, td = step(env, td)
    v0 = nxt["com_vel"][:, 0].double()
    if field == "xfrc_applied":
        env.physics[1].data.xfrc_applied[env.physics[1].model.body("pelvis").id, 0] = force
    else:
        env.physics[1].data.qfrc_applied[0] = force  # the free joint's x: a force at the pelvis
    for _ in range(steps):
        nxt, td = step(env, td)
    getattr(env.physics[1].data, field)[:] = 0.0
    for _ in range(3):
        nxt, td = step(env, td)
    dv = nxt["com_vel"][:, 0].double() - v0
    expected = force * steps * env.control_timestep / _mass(env.physics[1])
    assert dv[1].item() == pytest.approx(expected, rel=RTOL_MOMENTUM)
    assert abs(dv[0].item()) < 1e-3
    assert not nxt["done"].any()
    for _ in range(3):  # cleared: no more change
        nxt, td = step(env, td)
    assert nxt["com_vel"][1, 0].double() - v0[1] == pytest.approx(dv[1].item(), abs=1e-3)
    env.close()


def test_applied_force_suite_env():
    """The single-robot suite env (dm_control's own ``mj_step``) gives the same F Δt / m."""
    env = suites.load("biped", "walk", task_kwargs={"random": 0})
    env.reset()
    _lift(env.physics)
    v0 = env.step(np.zeros(21)).observation["com_vel"][0]
    env.physics.data.xfrc_applied[env.physics.model.body("pelvis").id, 0] = 1000.0
    for _ in range(50):
        ts = env.step(np.zeros(21))
    expected = 1000.0 * 50 * biped.DEFAULT_CONTROL_TIMESTEP / _mass(env.physics)
    assert ts.observation["com_vel"][0] - v0 == pytest.approx(expected, rel=RTOL_MOMENTUM)


def test_push_schedule():
    """push_force acts on the pelvis during [push_time, push_time + push_duration) of each
    episode: F D / m, after a reset again."""
    force, push_time, duration = np.array([300.0, -150.0, 0.0]), 0.02, 0.1
    env = make_env("walk", num_envs=1, seed=0, push_force=force, push_time=push_time,
                   push_duration=duration)
    for episode in range(2):
        td = env.reset()
        _lift(env.physics[0])
        times, com_vel = [], []
        for _ in range(80):
            nxt, td = step(env, td)
            times.append(nxt["time"][0, 0].item())
            com_vel.append(nxt["com_vel"][0, :2].double().numpy())
        times, com_vel = np.array(times), np.array(com_vel)
        dv = com_vel - com_vel[0]
        np.testing.assert_allclose(dv[-1], force[:2] * duration / _mass(env.physics[0]),
                                   rtol=RTOL_MOMENTUM, atol=1e-3)
        # Nothing before the push, nothing after it (readings lag by one 1 ms physics step).
        np.testing.assert_allclose(dv[times <= push_time], 0.0, atol=1e-4)
        after = times > push_time + duration + 0.002
        np.testing.assert_allclose(dv[after], dv[after][:1].repeat(after.sum(), 0), atol=1e-3)
    env.close()
    for bad in ({"push_force": (1.0, 2.0)}, {"push_force": (0, 0, np.nan)},
                {"push_force": (1, 0, 0), "push_duration": 0.0},
                {"push_force": (1, 0, 0), "push_time": -1.0}):
        with pytest.raises(ValueError, match="push"):
            make_env("walk", 1, **bad)


# -- slope ----------------------------------------------------------------------------------------

def test_slope_env():
    """make_env("slope", slope_deg=...) is seeded like the suite task, and its fall test measures
    the pelvis height above the slope: robot 0 stands 0.9 m above the downhill slope at x = 10 m
    (world z -0.51), robot 1 only 0.5 m."""
    env = make_env("slope", num_envs=2, seed=3, slope_deg=-10.0)
    td = env.reset()
    suite_env = suites.load("biped", "slope", task_kwargs={"random": 3, "slope_deg": -10.0})
    np.testing.assert_allclose(td["joint_pos"][0].numpy(), suite_env.reset().observation["joint_pos"],
                               rtol=1e-6)
    for physics, height in zip(env.physics, (0.9, 0.5)):
        physics.data.qpos[0] = 10.0
        physics.data.qpos[2] = env.tasks[0].ground_height(10.0) + height
    nxt, _ = step(env, td)
    assert nxt["terminated"][:, 0].tolist() == [False, True]
    assert nxt["pelvis_pos"][0, 2] < 0.0
    check_env_specs(env)
    env.close()
