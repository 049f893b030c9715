"""The Table I metrics and the comparison of two controllers (:mod:`b4lc_torch.metrics.table1`)."""
import math

import pytest
import torch

from b4lc_torch import metrics as M
from b4lc_torch import reports
from b4lc_torch.control.modes import INITIATION
from b4lc_torch.metrics.table1 import table1
from tests.metrics_rollouts import end_at, make_td, set_heel_strikes


def test_per_cycle_torques_and_clipping():
    td = make_td(B=2, T=60, dt=0.025)          # every row a sample: cycle sum = Σ rows
    set_heel_strikes(td, 0, 0, [10, 30, 50])
    set_heel_strikes(td, 0, 1, [20, 40])
    t = torch.arange(60.0)
    td["action"][0, :, 4] = t                  # left ankle
    td["action"][0, :, 10] = -1.0              # right ankle: |.| counts
    td["action"][0, :, 2] = 2.0                # hips
    td["action"][0, :, 8] = -2.0
    td["action"][0, :, 0] = 1e6                # another joint: not counted
    ankle = M.ankle_torque_per_cycle(td)
    sums = [t[10:30].sum() + 20, t[20:40].sum() + 20, t[30:50].sum() + 20]
    assert ankle[0].item() == pytest.approx(sum(sums).item() / 3)
    assert math.isnan(ankle[1].item())         # no complete cycle
    assert M.hip_torque_per_cycle(td)[0].item() == pytest.approx(80.0)
    low, high = -torch.full((21,), 35.0), torch.full((21,), 35.0)
    clipped = M.ankle_torque_per_cycle(td, limits=(low, high))
    c = t.clamp(max=35.0)
    sums = [c[10:30].sum() + 20, c[20:40].sum() + 20, c[30:50].sum() + 20]
    assert clipped[0].item() == pytest.approx(sum(sums).item() / 3)
    t1 = table1(td)
    assert set(t1.keys()) == {"ankle_torque_per_cycle", "hip_torque_per_cycle",
                              "velocity_deviation_pct", "xcom_deviation_per_cycle"}


def test_xcom_deviation_per_cycle_at_25ms():
    td = make_td(B=1, T=60, dt=0.005)          # k = 5
    set_heel_strikes(td, 0, 0, [10, 30, 50])
    td["b4lc", "delta_xcom"][:] = -0.01
    # 20-row cycles starting at rows 10 and 30 hold samples 10,15,20,25 / 30,35,40,45.
    assert M.xcom_deviation_per_cycle(td).item() == pytest.approx(0.04)


def test_velocity_deviation_first_10s_of_cyclic_walking():
    td = make_td(B=2, T=40, dt=0.5)            # 10 s = 20 rows
    td["next", "b4lc", "mode"][:, :4] = INITIATION
    td["com_vel"][:, 4:24, 0] = 1.0
    td["com_vel"][:, 24:, 0] = 5.0             # after the window: ignored
    end_at(td, 1, 9)                           # robot 1: rows 4..9 only
    td["com_vel"][1, 4:10, 0] = 1.5
    dev = M.velocity_deviation_pct(td, v_ref=1.2)
    assert dev.tolist() == pytest.approx([0.2 / 1.2 * 100, 0.3 / 1.2 * 100])
    td["next", "b4lc", "mode"][0] = INITIATION
    assert math.isnan(M.velocity_deviation_pct(td)[0].item())


def test_table1_comparison_means_stds_and_improvement():
    def result(values):
        return {"episodes": [{k: v for k in M.TABLE1_KEYS} for v in values]}

    rows = M.table1_comparison(result([2.0, 4.0, None]), result([1.0, 2.0, 3.0]))
    for k in M.TABLE1_KEYS:
        assert rows["before"][k] == {"mean": 3.0, "std": 1.0, "n": 2}  # None: metric undefined
        assert rows["after"][k]["mean"] == 2.0 and rows["after"][k]["n"] == 3
        assert abs(rows["improvement"][k] - (-100.0 / 3)) < 1e-9


def episode(seed, fell=False, steps=30, **metrics):
    row = {"seed": seed, "fell": fell, "steps": steps}
    row.update({k: metrics.get(k) for k in M.TABLE1_KEYS})
    return row


def test_paired_comparison_per_seed_and_mcnemar():
    before = {"episodes": [episode(i, ankle_torque_per_cycle=100.0 + i, hip_torque_per_cycle=50.0)
                           for i in range(10)]}
    after = {"episodes": [episode(i, fell=i < 2, steps=5 if i < 2 else 30,
                                  ankle_torque_per_cycle=90.0 + i + 0.1 * (i % 3),
                                  hip_torque_per_cycle=50.0 if i % 2 else None)
                          for i in reversed(range(10))]}          # order does not matter: seeds pair
    rows = M.paired_comparison(before, after)
    ankle = rows["ankle_torque_per_cycle"]
    assert ankle["n"] == 10 and ankle["diff_mean"] == pytest.approx(-10 + 0.1 * 9 / 10)
    assert ankle["change_pct"] == pytest.approx(100 * ankle["diff_mean"] / 104.5)
    assert ankle["p_t"] < 1e-6 and ankle["p_wilcoxon"] < 0.01
    hip = rows["hip_torque_per_cycle"]
    assert hip["n"] == 5 and hip["diff_mean"] == 0.0 and hip["p_t"] is None   # no spread: no test
    assert rows["velocity_deviation_pct"]["n"] == 0
    assert rows["success"] == {"n": 10, "after_only": 0, "before_only": 2, "p_mcnemar": pytest.approx(0.5)}
    text = reports.format_paired(rows, ("off", "learned"))
    assert "learned - off" in text and "McNemar p = 0.5" in text
