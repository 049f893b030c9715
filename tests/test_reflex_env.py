"""Tests of the reflex env (``b4lc_torch.envs.make_reflex_env``), the Gaussian CFV actor, the
missing-primer error and the A2C example."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type, step_mdp

from b4lc_torch import metrics
from b4lc_torch.control.controller import B4LC
from b4lc_torch.control.modes import CYCLIC_WALKING
from b4lc_torch.control.presets import load_config
from b4lc_torch.envs import ReflexEnv, make_reflex_env
from b4lc_torch.rollout import rollout_batch
from b4lc_torch.modules import CFVNetwork, RBFBasis, make_cfv_actor

ROOT = Path(__file__).resolve().parents[1]
CONFIG = load_config("hand_tuned")


def run_to_end(env, td, policy):
    """Steps until every robot's episode has ended; returns the per-step outputs ``[T]``."""
    rows = []
    while True:
        td.set("action", policy(td))
        td = env.step(td)
        rows.append(td.get("next").clone())
        if bool(td.get(("next", "done")).all()):
            return rows
        td = step_mdp(td)


@pytest.mark.parametrize("num_envs", [1, 8])
def test_check_env_specs(num_envs):
    env = make_reflex_env("rough", num_envs, seed=0, steps=3)
    assert isinstance(env, ReflexEnv) and env.batch_size == torch.Size([num_envs])
    assert env.action_spec.shape == (num_envs, 2) and float(env.action_spec.space.high.max()) == 60.0
    check_env_specs(env)
    env.close()


class FromCyclicWalking(nn.Module):
    """The CFV ``net`` from the first CFV decision of cyclic walking on (the integral of the
    speed error starts there), 0 before it: what the reflex env holds before its first step."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, state, error, integral):
        return self.net(state) * (integral != 0)


def test_steps_are_the_controller_with_its_cfv_and_rewards_are_eq14():
    net = CFVNetwork(RBFBasis((2, 5, 2)), max_torque=60.0, init_std=15.0, seed=3)
    n, steps, k = 2, 3, 3.0
    ref = rollout_batch(B4LC(CONFIG, cfv=FromCyclicWalking(net)), "rough", n, 5, time_limit=25.0,
                        step_limit=steps)
    env = make_reflex_env("rough", n, seed=5, steps=steps, reward_gain=k)
    with torch.no_grad():
        rows = run_to_end(env, env.reset(), lambda td: net(td.get("cfv_state")))
    env.close()
    out = torch.stack(rows, 1)
    # Eq. (14) at the 25 ms samples of the reference episode, from its first CFV decision of
    # cyclic walking on (where the reflex env's first step starts).
    r, valid = metrics.xcom_rewards(ref, k)
    decision = ((ref.get(("next", "b4lc", "cfv_clock")) == 0)
                & (ref.get(("next", "b4lc", "mode")) == CYCLIC_WALKING)).squeeze(-1)
    first = decision.float().argmax(1)
    rows_of_samples = torch.arange(r.shape[1]) * metrics.sample_stride(0.002)
    expected = (r * (valid & (rows_of_samples >= first[:, None]))).sum(1)
    torch.testing.assert_close(out.get("reward").squeeze(-1).sum(1), expected, rtol=1e-5, atol=1e-5)
    # One reward sample per decision, and the episodes end alike.
    assert ((out.get("reward").squeeze(-1) > 0).sum(1) == (valid & (rows_of_samples >= first[:, None])).sum(1)).all()
    torch.testing.assert_close(out.get("walking_steps")[:, -1, 0], metrics.walking_steps(ref))
    assert torch.equal(out.get("terminated")[:, -1, 0], metrics.fell(ref))


def test_action_is_held_until_the_next_decision():
    env = make_reflex_env("walk", 2, seed=0, steps=6)
    td = env.reset()
    holds = []
    hook = env.controller.register_forward_hook(
        lambda module, args, out: holds.append(out.get(("next", "b4lc", "cfv_hold")).clone()))
    for action in ([[10.0, -20.0], [70.0, -5.0]], [[-3.0, 4.0], [0.5, -80.0]]):
        holds.clear()
        t0 = env.base._time.copy()
        td.set("action", torch.tensor(action))
        td = step_mdp(env.step(td))
        held = torch.tensor(action).clamp(-60.0, 60.0)  # the preset's cfv.max_torque
        stride = metrics.sample_stride(env.controller.dt)
        assert len(holds) == stride + 1  # the decision's control steps, then the next decision's input
        assert all(torch.equal(h, held) for h in holds)
        assert env.base._time - t0 == pytest.approx([stride * env.controller.dt] * 2)
    hook.remove()
    env.close()


def test_partial_reset_restarts_only_the_robots_asked_for():
    env = make_reflex_env("walk", 2, seed=0, steps=10)
    td = env.reset()
    first_decision = env.base._time.copy()
    for _ in range(5):
        td.set("action", torch.zeros(2, 2))
        td = step_mdp(env.step(td))
    before, time_before = td.get("cfv_state").clone(), env.base._time.copy()
    out = env.reset(td.set("_reset", torch.tensor([[True], [False]])))
    assert env.base._time[1] == time_before[1] and torch.equal(out.get("cfv_state")[1], before[1])
    assert env.base._time[0] == pytest.approx(first_decision[0], abs=0.1) and env.base._time[0] < time_before[0]
    assert not out.get("done").any()
    td = out.clone()
    td.set("action", torch.zeros(2, 2))
    nxt = env.step(td).get("next")
    assert (nxt.get("reward") > 0).all() and not nxt.get("done").any()
    env.close()


@pytest.mark.parametrize("task,ground", [("rough", {"max_height": 0.04}), ("steps", {"step_height": -0.1})])
def test_runtime_state_continues_the_episodes_bit_identically(task, ground):
    """A fresh env given another's runtime state mid-episode on rough ground or steps (its
    terrain, RNG and counters included) steps on as that env does, through the next resets too."""
    env, twin = (make_reflex_env(task, 2, seed=seed, steps=2, **ground) for seed in (3, 4))
    td = env.reset()
    twin.reset()  # other terrains and initial noise than env's
    actions = torch.linspace(-20, 20, 2 * 80).reshape(80, 2)
    for a in actions[:10]:
        td = env.step_and_maybe_reset(td.set("action", a.expand(2, 2)))[1]
    twin.load_runtime_state(env.runtime_state())
    for model, twin_model in zip(env.base._models, twin.base._models):  # the same ground
        np.testing.assert_array_equal(model.geom_pos, twin_model.geom_pos)
        np.testing.assert_array_equal(model.geom_size, twin_model.geom_size)
    twin_td, after_reset = td.clone(), 0
    for a in actions[10:]:
        out, td = env.step_and_maybe_reset(td.set("action", a.expand(2, 2)))
        twin_out, twin_td = twin.step_and_maybe_reset(twin_td.set("action", a.expand(2, 2)))
        assert (out == twin_out).all()
        after_reset += after_reset > 0 or bool(out.get(("next", "done")).any())
        if after_reset == 3:  # two decisions after a robot's reset
            break
    assert after_reset == 3
    assert env.base._steps.steps.tolist() == twin.base._steps.steps.tolist()
    env.close()
    twin.close()


def test_done_at_a_fall_and_robots_are_independent():
    env = make_reflex_env("walk", 2, seed=0, steps=10)
    td = env.reset()
    physics = env.base.physics[0]
    physics.data.xfrc_applied[physics.model.body("pelvis").id, 0] = 600.0  # N, pushes robot 0 over
    for _ in range(60):
        td = env.step(td.set("action", torch.zeros(2, 2)))
        if td.get(("next", "done"))[0]:
            break
        td = step_mdp(td)
    nxt = td.get("next")
    assert nxt.get("terminated")[0] and not nxt.get("truncated")[0] and not nxt.get("done")[1]
    time_at_fall = env.base._time[0]
    nxt = env.step(step_mdp(td).set("action", torch.zeros(2, 2))).get("next")  # robot 0 stays down
    assert nxt.get("done")[0] and nxt.get("reward")[0] == 0 and env.base._time[0] == time_at_fall
    assert not nxt.get("done")[1] and nxt.get("reward")[1] > 0
    env.close()


def test_env_rejects_bad_settings():
    with pytest.raises(ValueError, match="steps must be >= 2"):
        make_reflex_env("walk", 1, steps=1)
    with pytest.raises(ValueError, match="max_torque"):
        make_reflex_env("walk", 1, max_torque=0.0)


def test_actor_mean_is_the_cfv_network():
    net = CFVNetwork(RBFBasis((2, 5, 2)), max_torque=60.0, init_std=20.0, seed=1)
    actor = make_cfv_actor(net, sigma_init=5.0, sigma_min=1.0, sigma_max=15.0)
    td = TensorDict({"cfv_state": torch.rand(64, 2, 3)}, batch_size=[64])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        mean = actor(td.clone()).get("action")
    torch.testing.assert_close(mean, net(td.get("cfv_state")))
    sampled = actor(td.clone())
    assert sampled.get("action").shape == (64, 2) and sampled.get("action_log_prob").shape == (64,)
    torch.testing.assert_close(sampled.get("scale"), torch.full((64, 2), 5.0))
    with pytest.raises(ValueError, match="sigma_init"):
        make_cfv_actor(net, sigma_init=20.0, sigma_min=1.0, sigma_max=15.0)


def test_missing_primer_names_the_fix():
    env_obs = TensorDict({k: torch.zeros(1, d) for k, d in (("joint_pos", 21), ("joint_vel", 21))}, batch_size=[1])
    with pytest.raises(KeyError, match="make_primer"):
        B4LC(CONFIG)(env_obs)


def test_a2c_example_trains():
    res = subprocess.run([sys.executable, str(ROOT / "examples" / "reflex_a2c.py"), "--batches", "2",
                          "--envs", "2", "--decisions", "16", "--steps", "2"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "batch 1: reward/decision" in res.stdout
    assert len((ROOT / "examples" / "reflex_a2c.py").read_text().splitlines()) <= 50
