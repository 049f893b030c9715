"""The per-step readings of :mod:`b4lc_torch.metrics.episode` on hand-built rollouts."""
import math

import pytest
import torch

from b4lc_torch import metrics as M
from b4lc_torch.control.phases import LEG_SWING
from tests.metrics_rollouts import end_at, make_td


def test_episode_mask_up_to_first_done():
    td = make_td(B=3, T=10)
    end_at(td, 0, 5)
    end_at(td, 0, 8)          # a second episode after the auto-reset: ignored
    end_at(td, 1, 9, terminated=False)
    mask = M.episode_mask(td)
    assert mask.shape == (3, 10) and mask.dtype == torch.bool
    assert mask[0].tolist() == [True] * 6 + [False] * 4
    assert mask[1].all() and mask[2].all()


def test_walking_steps_and_fell_ignore_rows_after_done():
    td = make_td(B=3, T=10)
    td["next", "step_count"][:] = torch.arange(10.0)[None, :, None]
    end_at(td, 0, 4)                              # fell after 4 steps
    td["next", "step_count"][0, 5:] = 99.0        # new episode: ignored
    end_at(td, 1, 6, terminated=False)            # step / time limit
    td["next", "terminated"][1, 8] = True         # after the first done: ignored
    assert M.walking_steps(td).tolist() == [4.0, 6.0, 9.0]
    assert M.fell(td).tolist() == [True, False, False]


@pytest.mark.parametrize("dt,k", [(0.002, 13), (0.005, 5), (0.001, 25), (0.025, 1), (0.05, 1)])
def test_sample_stride(dt, k):
    assert M.sample_stride(dt) == k


def test_sample_mask_and_control_dt():
    td = make_td(B=1, T=23, dt=0.005)
    assert M.control_dt(td) == pytest.approx(0.005)
    end_at(td, 0, 17)
    assert torch.nonzero(M.sample_mask(td)[0]).flatten().tolist() == [0, 5, 10, 15]


def test_mean_speed_over_steps_5_to_30():
    td = make_td(B=2, T=40)
    steps = torch.arange(40.0)
    td["step_count"][:] = steps[None, :, None]
    td["com_vel"][..., 0] = steps              # speed = step count, to check the window
    assert M.mean_speed(td)[0].item() == pytest.approx(steps[5:30].mean().item())
    td["step_count"][1] = 3.0
    assert math.isnan(M.mean_speed(td)[1].item())


def test_fall_diagnosis_reads_the_last_window_of_each_episode():
    td = make_td(B=2, T=200, dt=0.01)           # 1 s = 100 rows, 0.8 s = 80
    td["com_vel"][0, :, 0] = 1.0
    td["com_vel"][0, 5, 0] = 9.0                # before robot 0's last second: not seen
    td["com_vel"][0, 150, 0] = 2.5
    end_at(td, 1, 49)                           # robot 1: a 0.5 s episode
    td["com_vel"][1, :50, 0] = torch.linspace(1.0, 2.0, 50)
    td["com_vel"][1, 60, 0] = 7.0               # after robot 1's episode: not seen
    assert M.end_peak_speed(td).tolist() == pytest.approx([2.5, 2.0])
    force = torch.zeros(2, 200, 4)
    force[:, :, 2] = 500.0                      # right foot down throughout ...
    td["next", "b4lc", "phase"][:, :, 1] = LEG_SWING
    td["next", "foot_force"] = force            # ... while in leg swing
    assert M.end_swing_contact(td).tolist() == pytest.approx([0.8, 0.5])
    force[:, :, 2] = 20.0                       # below the 50 N threshold
    assert M.end_swing_contact(td).tolist() == [0.0, 0.0]
