"""The EM-RL reward of Eq. (14) and return of Eq. (11) (:mod:`b4lc_torch.metrics.emrl_return`), on
tensors and on hand-built rollouts."""
import math

import pytest
import torch

from b4lc_torch import metrics as M
from b4lc_torch.constants import CFV_PERIOD
from b4lc_torch.metrics.emrl_return import episode_return, reward_from_xcom
from tests.metrics_rollouts import end_at, make_td


def test_reward_and_return_helpers():
    assert CFV_PERIOD == 0.025
    d = torch.tensor([0.0, 0.1, -0.1, 2.0])
    r = reward_from_xcom(d, k=5.0)
    torch.testing.assert_close(r, torch.exp(-5.0 * d.abs()))
    assert r[0] == 1.0 and (r > 0).all() and (r <= 1).all()
    with pytest.raises(ValueError):
        reward_from_xcom(d, k=0.0)
    rewards = torch.tensor([[1.0, 2.0, 3.0, 4.0], [0.5, 0.5, 0.5, 0.5]])
    torch.testing.assert_close(episode_return(rewards), torch.tensor([10.0, 2.0]))
    mask = torch.tensor([[True, True, False, False], [True, True, True, True]])
    torch.testing.assert_close(episode_return(rewards, mask), torch.tensor([3.0, 2.0]))
    # TorchRL layout: rewards [K, T, 1], mask [K, T]
    torch.testing.assert_close(
        episode_return(rewards.unsqueeze(-1), mask, dim=-2), torch.tensor([[3.0], [2.0]])
    )


def test_reward_is_exp_minus_k_abs_xcom_at_samples():
    td = make_td(B=2, T=26, dt=0.002)          # 13 rows per sample: rows 0 and 13
    dx = torch.linspace(-0.5, 0.5, 26)
    td["b4lc", "delta_xcom"][:] = dx[None, :, None]
    end_at(td, 1, 5)                           # robot 1: only sample row 0 is valid
    r, valid = M.xcom_rewards(td, k=3.0)
    torch.testing.assert_close(r[0], torch.exp(-3.0 * dx[[0, 13]].abs()))
    torch.testing.assert_close(r, reward_from_xcom(dx[[0, 13]].expand(2, 2), 3.0))
    assert valid.tolist() == [[True, True], [True, False]]
    R = M.xcom_return(td, k=3.0)
    torch.testing.assert_close(R, episode_return(r, valid, dim=1))
    assert R[1].item() == pytest.approx(math.exp(-3.0 * 0.5))


def test_return_per_step_is_the_mean_reward_times_the_walking_steps():
    """Eq. (11) per walking step: a robot that walks its steps in half the time earns the same,
    where the sum over 25 ms samples (Eq. (11)) pays it half; no step at all earns half a step."""
    td = make_td(B=2, T=520, dt=0.002)                       # 40 samples of 13 rows
    td["b4lc", "delta_xcom"][:] = 0.1
    td["next", "step_count"][:] = 10.0                       # both walk 10 steps ...
    end_at(td, 1, 259)                                       # ... robot 1 in half the time
    per_time, per_step = M.xcom_return(td, k=3.0), M.xcom_return_per_step(td, k=3.0)
    assert per_time[1].item() == pytest.approx(per_time[0].item() / 2, rel=1e-6)
    torch.testing.assert_close(per_step, torch.full((2,), 10 * math.exp(-0.3)))
    td["next", "step_count"][1] = 0.0                        # a fall before the first heel strike
    assert M.xcom_return_per_step(td, k=3.0)[1].item() == pytest.approx(0.5 * math.exp(-0.3))
