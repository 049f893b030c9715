"""The PSO fitness of Eqs. (5)-(9) (:mod:`b4lc_torch.metrics.pso_fitness`) on hand-built rollouts,
and the rollout entries it reads."""
import math

import pytest
import torch

from b4lc_torch import metrics as M
from b4lc_torch.control.modes import INITIATION
from tests.metrics_rollouts import end_at, make_td


def test_f1_f2_accumulate_xcom_at_25ms_over_valid_steps():
    td = make_td(B=2, T=50, dt=0.005)          # k = 5 rows per 25 ms sample
    dx = torch.full((50,), 99.0)               # between samples: must not count
    dx[::5] = -0.1                             # |ΔXcom| = 0.1 at the samples
    td["b4lc", "delta_xcom"][:] = dx[None, :, None]
    td["next", "step_count"][:] = 4.0
    end_at(td, 0, 24)                          # robot 0: rows 0..24, samples 0,5,10,15,20
    terms = M.fitness_terms(td)
    assert terms["f1"].tolist() == [4.0, 4.0]
    assert terms["f2"].tolist() == pytest.approx([0.5 / 4, 1.0 / 4])
    assert terms["n_samples"].tolist() == [5, 10]


def test_f2_guard_when_no_walking_step():
    td = make_td(B=1, T=20, dt=0.025)          # every row is a sample
    td["b4lc", "delta_xcom"][:] = 0.2
    end_at(td, 0, 9)
    terms = M.fitness_terms(td)
    assert terms["f1"].item() == 0.0
    assert math.isfinite(terms["f2"].item()) and terms["f2"].item() == pytest.approx(10 * 0.2)


def test_f3_only_cyclic_walking_samples():
    td = make_td(B=2, T=40, dt=0.025)
    td["next", "b4lc", "mode"][:, :10] = INITIATION   # standing start at 0 m/s: excluded
    td["com_vel"][:, 10:, 0] = 1.0
    td["next", "b4lc", "mode"][1] = INITIATION        # robot 1 never walks
    terms = M.fitness_terms(td, v_ref=1.2)
    assert terms["f3"][0].item() == pytest.approx(0.2 ** 2)
    assert terms["n_cyclic"].tolist() == [30, 0]
    assert terms["f3"][1].item() == pytest.approx(1.2 ** 2)   # no cyclic walking: V_ref^2


def test_f4_mean_lock_hip_torque_both_legs():
    td = make_td(B=1, T=30, dt=0.002)
    td["b4lc", "lock_hip_torque"][:] = torch.tensor([-3.0, 1.0])
    td["b4lc", "lock_hip_torque"][0, 21:] = 1000.0     # after the fall: ignored
    end_at(td, 0, 20)
    assert M.fitness_terms(td)["f4"].item() == pytest.approx(4.0)


def test_f5_sagittal_hip_and_ankle_torque_per_walking_step_at_25ms():
    td = make_td(B=1, T=50, dt=0.005)                   # k = 5 rows per 25 ms sample
    td["action"][..., list(M.HIP_COLUMNS)] = torch.tensor([-10.0, 20.0])
    td["action"][..., list(M.ANKLE_COLUMNS)] = torch.tensor([5.0, -1.0])
    td["action"][:, 1::5] = 500.0                       # between samples: not counted
    td["action"][..., 0] = 999.0                        # another joint: not counted
    td["action"][0, 25:] = 1000.0                       # after the fall: ignored
    td["next", "step_count"][:] = 3.0
    end_at(td, 0, 24)                                   # samples 0, 5, 10, 15, 20
    assert M.fitness_terms(td)["f5"].item() == pytest.approx(5 * 36.0 / 3)
    k = dict(k1=1.0, k2=0.0, k3=0.0, k4=0.0)
    assert (M.fitness(td, **k)["fitness"] - M.fitness(td, **k, k5=0.5)["fitness"]).item() == pytest.approx(30.0)


def test_f6_squared_error_of_the_mean_cyclic_speed():
    td = make_td(B=2, T=50, dt=0.005)
    speed = torch.where(torch.arange(50) % 2 == 0, 0.6, 1.4)   # swings ±0.4 about 1.0 m/s
    td["com_vel"][..., 0] = speed
    td["com_vel"][1, :, 0] = 1.2
    terms = M.fitness_terms(td, v_ref=1.2)
    assert terms["f6"][0].item() == pytest.approx(0.04)         # the mean, not the swing
    assert terms["f3"][0].item() == pytest.approx(0.04 + 0.16)  # the samples' squared error
    assert terms["f6"][1].item() == pytest.approx(0.0)
    k = dict(k1=0.0, k2=0.0, k3=0.0, k4=0.0, v_ref=1.2)
    assert M.fitness(td, **k, k6=100.0)["fitness"][0].item() == pytest.approx(-4.0)


def test_fitness_eq5_weights_and_signs():
    td = make_td(B=3, T=40, dt=0.025)
    td["next", "step_count"][:] = torch.tensor([5.0, 5.0, 10.0])[:, None, None]
    td["b4lc", "delta_xcom"][:] = torch.tensor([0.1, 0.3, 0.1])[:, None, None]
    td["com_vel"][..., 0] = 1.0
    td["b4lc", "lock_hip_torque"][:] = 2.0
    k = dict(k1=2.0, k2=3.0, k3=5.0, k4=0.5)
    out = M.fitness(td, **k, v_ref=1.2)
    for key in ("f1", "f2", "f3", "f4", "fitness", "walking_steps", "fell"):
        assert out[key].shape == (3,)
    expected = 2.0 * out["f1"] - 3.0 * out["f2"] - 5.0 * out["f3"] - 0.5 * out["f4"]
    torch.testing.assert_close(out["fitness"], expected)
    assert out["f4"][0].item() == pytest.approx(4.0)
    assert out["fitness"][1] < out["fitness"][0]   # more ΔXcom: lower fitness (-k2 f2)
    assert out["fitness"][2] > out["fitness"][0]   # more walking steps: higher (+k1 f1)
    only_f1 = M.fitness(td, k1=1.0, k2=0.0, k3=0.0, k4=0.0)
    torch.testing.assert_close(only_f1["fitness"], only_f1["f1"])


def test_fitness_keys_are_all_the_fitness_reads():
    """rollout_batch(keys=FITNESS_KEYS) keeps what fitness() and xcom_return() read: same values."""
    from b4lc_torch.control import load_controller
    from b4lc_torch.rollout import rollout_batch

    policy = load_controller("hand_tuned")
    full = rollout_batch(policy, "walk", 2, 3, time_limit=1.2)
    kept = rollout_batch(policy, "walk", 2, 3, time_limit=1.2, keys=M.FITNESS_KEYS)
    assert set(kept.keys(True, True)) < set(full.keys(True, True))
    for key, value in M.fitness(full, 1.0, 1.0, 5.0, 0.2).items():
        assert torch.equal(value, M.fitness(kept, 1.0, 1.0, 5.0, 0.2)[key]), key
    assert torch.equal(M.xcom_return(full, 3.0), M.xcom_return(kept, 3.0))
