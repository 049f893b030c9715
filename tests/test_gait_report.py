"""The gait report (:mod:`b4lc_torch.fitness` gait measures, :mod:`b4lc_torch.evaluation`
bounds and formatting) on synthetic walking and running contact sequences."""
import math

import pytest
import torch

from b4lc_torch import evaluation as E
from b4lc_torch import fitness as F
from b4lc_torch.control.modes import CYCLIC_WALKING
from b4lc_torch.control.phases import LEG_SWING, STABILIZATION, WEIGHT_ACCEPTANCE
from tests.test_fitness import make_td

DT = 0.01
BW = 700.0


def gait_td(stride=100, stance=60, cycles=6, offset=50, load=700.0):
    """One robot, left leg: heel strike every ``stride`` rows from row 0, loaded ``stance`` rows;
    the right leg the same shifted by ``offset`` rows. Knee: a 0.3 rad bump in the first half of
    stance, 1.1 rad in swing. Pelvis height: 0.92 + 0.02 sin(4 pi t / stride)."""
    T = stride * cycles
    td = make_td(B=1, T=T, dt=DT)
    force = torch.zeros(1, T, 4)
    knee = torch.zeros(1, T, 21)
    phase = torch.full((T, 2), LEG_SWING, dtype=torch.int64)
    feet = torch.zeros(1, T, 6)
    for leg, shift in ((0, 0), (1, offset)):
        for c in range(-1, cycles + 1):
            s = c * stride + shift
            if s + stance <= 0 or s >= T:
                continue
            rows = torch.arange(max(s, 0), min(s + stance, T))
            x = (rows - s).float() / stance
            force[0, rows, 2 * leg] = load * (0.5 + 0.5 * torch.sin(math.pi * x))  # peak = load
            knee[0, rows, F.KNEE_COLUMNS[leg]] = 0.3 * torch.sin(2 * math.pi * x).clamp_min(0)
            phase[rows, leg] = STABILIZATION
            if s >= 0:
                phase[s, leg] = WEIGHT_ACCEPTANCE
            sw = torch.arange(max(s + stance, 0), max(min(s + stride, T), max(s + stance, 0)))
            knee[0, sw, F.KNEE_COLUMNS[leg]] = 1.1 * torch.sin(math.pi * (sw - s - stance).float()
                                                              / (stride - stance))
            feet[0, rows, 3 * leg] = 0.65 * (c + shift / stride)  # the foot stays where it landed
    prev = torch.cat([phase[:1], phase[:-1]])
    td["next", "b4lc", "phase"][0] = phase
    td["b4lc", "phase"][0] = prev
    td["next", "foot_force"] = force
    td["next", "joint_pos"] = knee
    td["next", "foot_pos"] = feet
    t = torch.arange(T, dtype=torch.float32)
    pelvis = torch.zeros(1, T, 3)
    pelvis[0, :, 2] = 0.92 + 0.02 * torch.sin(4 * math.pi * t / stride)
    td["next", "pelvis_pos"] = pelvis
    return td


def test_walk_measures_on_a_synthetic_walk():
    td = gait_td()
    g = F.gait_report(td, body_weight=BW)
    assert g["flight_fraction"].item() == 0.0
    # Each leg loaded 60 of 100 rows, offset 50: both loaded 2 x 10 of every 100 rows.
    assert g["stance_fraction"].item() == pytest.approx(0.6, abs=0.01)
    assert g["double_support_fraction"].item() == pytest.approx(0.2, abs=0.01)
    assert g["step_time"].item() == pytest.approx(50 * DT)
    assert g["step_length"].item() == pytest.approx(0.325, abs=1e-5)
    assert g["peak_grf_bw"].item() == pytest.approx(1.0, abs=3e-3)
    assert g["stance_knee_flexion"].item() == pytest.approx(0.3, abs=0.01)
    assert g["swing_knee_flexion"].item() == pytest.approx(1.1, abs=0.01)
    assert g["pelvis_excursion"].item() == pytest.approx(0.04, abs=1e-3)


def test_run_has_flight_and_no_double_support():
    td = gait_td(stance=35, load=2100.0)
    g = F.gait_report(td, body_weight=BW)
    assert g["flight_fraction"].item() == pytest.approx(0.3, abs=0.02)
    assert g["double_support_fraction"].item() == 0.0
    assert g["stance_fraction"].item() == pytest.approx(0.35, abs=0.01)
    assert g["peak_grf_bw"].item() == pytest.approx(3.0, abs=3e-3)


def test_chatter_is_debounced_and_incomplete_stances_are_left_out():
    td = gait_td()
    force = td["next", "foot_force"]
    force[0, 20:22, 0] = 0.0                       # a 20 ms gap in a stance: still one stance
    force[0, 75, 0] = 500.0                        # a 10 ms touch in swing: not a stance
    runs = F.stance_runs(td)[0]
    left = [(s, e) for s, e, leg in runs if leg == 0]
    # The stance at row 0 starts the episode (incomplete); the last one ends with it.
    assert left[0] == (100, 160) and len(left) == 5
    assert F.foot_down(td)[0, 20, 0] and not F.foot_down(td)[0, 75, 0]
    swings = [(s, e) for s, e, leg in F.swing_runs(td)[0] if leg == 0]
    assert swings[0] == (160, 200)


def test_only_cyclic_walking_counts():
    td = gait_td()
    td["next", "b4lc", "mode"][:] = 0
    g = F.gait_report(td, body_weight=BW)
    assert all(math.isnan(g[k].item()) for k in E.GAIT_KEYS)
    td["next", "b4lc", "mode"][:] = CYCLIC_WALKING
    assert not math.isnan(F.gait_report(td, body_weight=BW)["step_time"].item())


def test_walk_bounds_and_violation():
    inside = {"mean_speed": 1.2, "flight_fraction": 0.0, "double_support_fraction": 0.2,
              "stance_fraction": 0.6, "step_time": 0.55, "peak_grf_bw": 1.2,
              "stance_knee_flexion": 0.3, "swing_knee_flexion": 1.1}
    assert E.walk_violation(inside) == 0.0 and E.is_walk(inside)
    run = dict(inside, flight_fraction=0.42, peak_grf_bw=3.3)
    assert E.walk_violation(run) == pytest.approx((0.42 - 0.02) / 0.02 + (3.3 - 1.5) / 0.2)
    assert not E.is_walk(run)
    assert E.walk_violation(dict(inside, step_time=None)) == 5.0


def test_gait_report_is_summarised_and_printed_beside_the_human_values():
    td = gait_td()
    td["com_vel"][..., 0] = 1.2
    result = E.summarise(td, steps=30)
    for k in E.GAIT_KEYS:
        assert k in result["summary"] and k in result["episodes"][0]
    assert result["summary"]["double_support_fraction"] == pytest.approx(0.2, abs=0.01)
    text = E.format_gait_report(result["summary"])
    assert "double_support_fraction" in text and "0.2-0.24" in text and "BW" in text


def episode(seed, fell=False, steps=30, **metrics):
    row = {"seed": seed, "fell": fell, "steps": steps}
    row.update({k: metrics.get(k) for k in E.TABLE1_KEYS})
    return row


def test_paired_comparison_per_seed_and_mcnemar():
    before = {"episodes": [episode(i, ankle_torque_per_cycle=100.0 + i, hip_torque_per_cycle=50.0)
                           for i in range(10)]}
    after = {"episodes": [episode(i, fell=i < 2, steps=5 if i < 2 else 30,
                                  ankle_torque_per_cycle=90.0 + i + 0.1 * (i % 3),
                                  hip_torque_per_cycle=50.0 if i % 2 else None)
                          for i in reversed(range(10))]}          # order does not matter: seeds pair
    rows = E.paired_comparison(before, after)
    ankle = rows["ankle_torque_per_cycle"]
    assert ankle["n"] == 10 and ankle["diff_mean"] == pytest.approx(-10 + 0.1 * 9 / 10)
    assert ankle["change_pct"] == pytest.approx(100 * ankle["diff_mean"] / 104.5)
    assert ankle["p_t"] < 1e-6 and ankle["p_wilcoxon"] < 0.01
    hip = rows["hip_torque_per_cycle"]
    assert hip["n"] == 5 and hip["diff_mean"] == 0.0 and hip["p_t"] is None   # no spread: no test
    assert rows["velocity_deviation_pct"]["n"] == 0
    assert rows["success"] == {"n": 10, "after_only": 0, "before_only": 2, "p_mcnemar": pytest.approx(0.5)}
    text = E.format_paired(rows, ("off", "learned"))
    assert "learned - off" in text and "McNemar p = 0.5" in text
