"""dm_control conformance of every ``biped`` task: the checks of ``dm_control/suite/suite_test.py``.

The tasks are read from the domain's registry (``suites.biped.SUITE``), so a new task is checked
without touching this file. Trajectories are short (random torques topple the robot within
~0.5 s anyway) to keep the module fast.

One check of dm_control is replaced on purpose: its benchmarking tasks take actions in [-1, 1],
the biped takes joint torques in N m (see :mod:`suites.biped`), so the action bounds are checked
against the actuators' ``ctrlrange`` instead, and the normalised-action wrappers are tested.
"""

import functools

import numpy as np
import pytest
import torch
from dm_control.rl import control
from dm_control.suite.wrappers import action_scale
from torchrl.envs import ActionScaling, TransformedEnv
from torchrl.envs.utils import check_env_specs

import suites
from b4lc_torch.envs import make_env
from suites import biped

TASKS = sorted(biped.SUITE)
# Random torques never complete a walking step (a heel strike after a flight), like the touch
# sensors dm_control exempts for its manipulators.
NEVER_CHANGES = {"step_count"}


def uniform_random_policy(action_spec, seed):
    rng = np.random.RandomState(seed)
    return lambda time_step: rng.uniform(action_spec.minimum, action_spec.maximum)


def step_environment(env, policy, num_episodes=2, max_steps_per_episode=50):
    for _ in range(num_episodes):
        time_step = env.reset()
        yield time_step
        for _ in range(max_steps_per_episode):
            time_step = env.step(policy(time_step))
            yield time_step
            if time_step.last():
                break


def make_trajectory(task, seed=0, **kwargs):
    env = suites.load("biped", task, task_kwargs={"random": seed})
    return list(step_environment(env, uniform_random_policy(env.action_spec(), seed), **kwargs))


@functools.lru_cache(maxsize=None)
def long_trajectory(task):
    """Two episodes of up to 150 random-action steps (0.3 s), shared by the tests below."""
    return make_trajectory(task, max_steps_per_episode=150)


def test_registry_has_the_tasks():
    assert {"walk", "rough", "slope", "steps"} <= set(TASKS)


@pytest.mark.parametrize("task", TASKS)
def test_components_have_names(task):
    model = suites.load("biped", task).physics.model
    for object_type, size_field in [("body", "nbody"), ("joint", "njnt"), ("geom", "ngeom"),
                                    ("site", "nsite"), ("camera", "ncam"), ("light", "nlight"),
                                    ("mesh", "nmesh"), ("hfield", "nhfield"), ("texture", "ntex"),
                                    ("material", "nmat"), ("equality", "neq"),
                                    ("tendon", "ntendon"), ("actuator", "nu"),
                                    ("sensor", "nsensor"), ("numeric", "nnumeric"),
                                    ("text", "ntext"), ("tuple", "ntuple")]:
        for idx in range(getattr(model, size_field)):
            assert model.id2name(idx, object_type) != "", f"unnamed {object_type} {idx}"


@pytest.mark.parametrize("task", TASKS)
def test_model_has_at_least_2_cameras(task):
    assert suites.load("biped", task).physics.model.ncam >= 2


@pytest.mark.parametrize("task", TASKS)
def test_task_conforms_to_spec(task):
    env = suites.load("biped", task)
    observation_spec, action_spec = env.observation_spec(), env.action_spec()
    # Joint torques in N m: the bounds are the actuators' ctrlrange, not dm_control's [-1, 1].
    ctrlrange = env.physics.model.actuator_ctrlrange
    np.testing.assert_array_equal(action_spec.minimum, ctrlrange[:, 0])
    np.testing.assert_array_equal(action_spec.maximum, ctrlrange[:, 1])
    for time_step in step_environment(env, uniform_random_policy(action_spec, None),
                                      num_episodes=3, max_steps_per_episode=10):
        obs = dict(time_step.observation)
        for name, spec in observation_spec.items():
            arr = obs.pop(name)
            assert arr.shape == spec.shape and arr.dtype == spec.dtype, name
            assert np.all(np.isfinite(arr)), name
        assert not obs, f"observations not in the spec: {sorted(obs)}"
        if time_step.first():
            assert time_step.reward is None and time_step.discount is None
        else:
            assert isinstance(time_step.reward, float) and 0.0 <= time_step.reward <= 1.0
            assert isinstance(time_step.discount, float) and 0.0 <= time_step.discount <= 1.0


@pytest.mark.parametrize("task", TASKS)
def test_environment_is_deterministic(task):
    trajectory1 = make_trajectory(task, max_steps_per_episode=20)
    trajectory2 = make_trajectory(task, max_steps_per_episode=20)
    assert len(trajectory1) == len(trajectory2)
    for time_step1, time_step2 in zip(trajectory1, trajectory2):
        assert time_step1.step_type == time_step2.step_type
        assert time_step1.reward == time_step2.reward
        assert time_step1.discount == time_step2.discount
        for key, value in time_step1.observation.items():
            np.testing.assert_array_equal(value, time_step2.observation[key], err_msg=key)


@pytest.mark.parametrize("task", TASKS)
def test_task_supports_environment_kwargs(task):
    env = suites.load("biped", task, environment_kwargs=dict(flat_observation=True))
    assert set(env.observation_spec()) == {control.FLAT_OBSERVATION_KEY}


@pytest.mark.parametrize("task", TASKS)
def test_observation_arrays_dont_share_memory(task):
    env = suites.load("biped", task)
    first = env.reset()
    second = env.step(np.zeros(env.action_spec().shape))
    for name, first_array in first.observation.items():
        assert not np.may_share_memory(first_array, second.observation[name]), name
        for physics_array in (env.physics.data.qpos, env.physics.data.qvel,
                              env.physics.data.sensordata):
            assert not np.may_share_memory(second.observation[name], physics_array), name


@pytest.mark.parametrize("task", TASKS)
def test_recorded_trajectory_keeps_each_step(task):
    """A list of time steps (a replay buffer) holds each step's observation, not the last one's."""
    trajectory = long_trajectory(task)
    joint_pos = np.array([ts.observation["joint_pos"] for ts in trajectory])
    assert not np.array_equal(joint_pos[1], joint_pos[2])
    env = suites.load("biped", task, task_kwargs={"random": 0})
    env.reset()
    np.testing.assert_array_equal(joint_pos[0], env.physics.data.qpos[7:])


@pytest.mark.parametrize("task", TASKS)
def test_observations_dont_contain_constant_elements(task):
    trajectory = long_trajectory(task)
    failures = {}
    for name in trajectory[0].observation:
        if name in NEVER_CHANGES:
            continue
        stacked = np.array([ts.observation[name] for ts in trajectory])
        is_constant = np.all(stacked == stacked[0], axis=0)
        if np.any(is_constant):
            failures[name] = is_constant
    assert not failures, f"constant observation elements: {failures}"


@pytest.mark.parametrize("task", TASKS)
def test_initial_state_is_randomized(task):
    env = suites.load("biped", task, task_kwargs={"random": 42})
    obs1, obs2 = env.reset().observation, env.reset().observation
    assert not all(np.all(obs1[k] == obs2[k]) for k in obs1)


# -- normalised actions -------------------------------------------------------------------------

def test_normalised_actions_dm_control():
    """dm_control's action_scale wrapper gives the [-1, 1] convention: 1 is the torque limit."""
    raw = suites.load("biped", "walk", task_kwargs={"random": 0})
    scaled = action_scale.Wrapper(suites.load("biped", "walk", task_kwargs={"random": 0}),
                                  minimum=-1.0, maximum=1.0)
    assert np.all(scaled.action_spec().minimum == -1) and np.all(scaled.action_spec().maximum == 1)
    unit = np.linspace(-1.0, 1.0, 21)
    raw.reset(), scaled.reset()
    for _ in range(5):
        a, b = raw.step(unit * raw.action_spec().maximum), scaled.step(unit)
    np.testing.assert_allclose(scaled.physics.data.ctrl, raw.physics.data.ctrl, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.observation["joint_pos"], a.observation["joint_pos"], atol=1e-9)


def test_normalised_actions_torchrl():
    """TorchRL's ActionScaling on the batched env: the policy acts in [-1, 1], the robot gets N m."""
    raw, env = make_env("walk", num_envs=2, seed=0), TransformedEnv(make_env("walk", 2, seed=0),
                                                                    ActionScaling())
    assert torch.all(env.action_spec.space.low == -1) and torch.all(env.action_spec.space.high == 1)
    unit = torch.linspace(-1.0, 1.0, 21).expand(2, 21)
    a = raw.step(raw.reset().set("action", unit * raw.action_spec.space.high))
    b = env.step(env.reset().set("action", unit))
    torch.testing.assert_close(a["next", "joint_pos"], b["next", "joint_pos"])
    torch.testing.assert_close(b["action"], unit)  # the policy's action is kept as it sent it
    check_env_specs(env)
    raw.close(), env.close()
