"""The gait report (:mod:`b4lc_torch.metrics.gait`: measures, walk bounds; its text:
:mod:`b4lc_torch.reports`) on synthetic walking and running contact sequences."""
import math

import pytest
import torch

from b4lc_torch import metrics as M
from b4lc_torch import reports
from b4lc_torch.control.modes import CYCLIC_WALKING, INITIATION
from b4lc_torch.control.phases import LEG_SWING, STABILIZATION, WEIGHT_ACCEPTANCE
from tests.metrics_rollouts import end_at, make_td, set_heel_strikes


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
            knee[0, rows, M.KNEE_COLUMNS[leg]] = 0.3 * torch.sin(2 * math.pi * x).clamp_min(0)
            phase[rows, leg] = STABILIZATION
            if s >= 0:
                phase[s, leg] = WEIGHT_ACCEPTANCE
            sw = torch.arange(max(s + stance, 0), max(min(s + stride, T), max(s + stance, 0)))
            knee[0, sw, M.KNEE_COLUMNS[leg]] = 1.1 * torch.sin(math.pi * (sw - s - stance).float()
                                                              / (stride - stance))
            feet[0, rows, 3 * leg] = 0.65 * (c + shift / stride)  # the foot stays where it landed
    prev = torch.cat([phase[:1], phase[:-1]])
    td["next", "b4lc", "phase"][0] = phase
    td["b4lc", "phase"][0] = prev
    td["next", "foot_force"] = force
    grf = torch.zeros(1, T, 6)
    grf[..., 2], grf[..., 5] = force[..., :2].sum(-1), force[..., 2:].sum(-1)  # level ground: all normals vertical
    td["next", "foot_grf"] = grf
    td["next", "joint_pos"] = knee
    td["next", "foot_pos"] = feet
    t = torch.arange(T, dtype=torch.float32)
    pelvis = torch.zeros(1, T, 3)
    pelvis[0, :, 2] = 0.92 + 0.02 * torch.sin(4 * math.pi * t / stride)
    td["next", "pelvis_pos"] = pelvis
    return td


def test_flight_fraction_counts_cyclic_rows_with_no_foot_down():
    td = make_td(B=2, T=20, dt=0.002)
    force = torch.zeros(2, 20, 4)
    force[:, :, 0] = 500.0                     # left heel down throughout ...
    force[0, 10:15, 0] = 0.0                   # ... but robot 0 flies for 5 rows
    force[0, 12, 3] = 0.5                      # a touch below the threshold is still flight
    td["next", "foot_force"] = force
    td["next", "b4lc", "mode"][:, :4] = INITIATION  # not cyclic walking: not counted
    end_at(td, 1, 9, terminated=False)
    force[1, 10:] = 0.0                        # robot 1's rows after its episode: ignored
    out = M.flight_fraction(td)
    assert out[0].item() == pytest.approx(5 / 16)
    assert out[1].item() == 0.0
    td["next", "b4lc", "mode"][:] = INITIATION
    assert torch.isnan(M.flight_fraction(td)).all()


def test_contact_time_is_foot_contact_per_heel_strike_in_cyclic_walking():
    td = make_td(B=2, T=40, dt=0.002)
    set_heel_strikes(td, 0, 0, [5])
    set_heel_strikes(td, 0, 1, [20])
    force = torch.zeros(2, 40, 4)
    force[0, 2:15, 0] = 300.0                  # left heel: 10 of its rows in cyclic walking
    force[0, 20:26, 3] = 300.0                 # right toe: 6 rows ...
    force[0, 22, 3] = 0.5                      # ... one below the threshold: a bounce, not a step
    force[1, :, :2] = 300.0                    # robot 1: a foot down throughout, no heel strike
    td["next", "foot_force"] = force
    td["next", "b4lc", "mode"][:, :5] = INITIATION  # not cyclic walking: not counted
    out = M.contact_time(td)
    assert out[0].item() == pytest.approx((10 + 5) * 0.002 / 2)
    assert torch.isnan(out[1])


def test_walk_measures_on_a_synthetic_walk():
    td = gait_td()
    g = M.gait_report(td, body_weight=BW)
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
    g = M.gait_report(td, body_weight=BW)
    assert g["flight_fraction"].item() == pytest.approx(0.3, abs=0.02)
    assert g["double_support_fraction"].item() == 0.0
    assert g["stance_fraction"].item() == pytest.approx(0.35, abs=0.01)
    assert g["peak_grf_bw"].item() == pytest.approx(3.0, abs=3e-3)


def test_peak_grf_is_the_net_vertical_force_not_the_touch_sum():
    """A foot wedged against a structure's walls: the touch sensors add the opposing contacts'
    normal forces (20 BW here), the net vertical force stays at the load."""
    td = gait_td()
    td["next", "foot_force"][..., 0] *= torch.where(td["next", "foot_force"][..., 0] > 0.9 * BW, 20.0, 1.0)
    g = M.gait_report(td, body_weight=BW)
    assert g["peak_grf_bw"].item() == pytest.approx(1.0, abs=3e-3)
    assert g["stance_fraction"].item() == pytest.approx(0.6, abs=0.01)  # stances come from the touch sensors


def test_chatter_is_debounced_and_incomplete_stances_are_left_out():
    td = gait_td()
    force = td["next", "foot_force"]
    force[0, 20:22, 0] = 0.0                       # a 20 ms gap in a stance: still one stance
    force[0, 75, 0] = 500.0                        # a 10 ms touch in swing: not a stance
    runs = M.stance_runs(td)[0]
    left = [(s, e) for s, e, leg in runs if leg == 0]
    # The stance at row 0 starts the episode (incomplete); the last one ends with it.
    assert left[0] == (100, 160) and len(left) == 5
    assert M.foot_down(td)[0, 20, 0] and not M.foot_down(td)[0, 75, 0]
    swings = [(s, e) for s, e, leg in M.swing_runs(td)[0] if leg == 0]
    assert swings[0] == (160, 200)


def test_only_cyclic_walking_counts():
    td = gait_td()
    td["next", "b4lc", "mode"][:] = 0
    g = M.gait_report(td, body_weight=BW)
    assert all(math.isnan(g[k].item()) for k in M.GAIT_KEYS)
    td["next", "b4lc", "mode"][:] = CYCLIC_WALKING
    assert not math.isnan(M.gait_report(td, body_weight=BW)["step_time"].item())


def test_walk_bounds_and_violation():
    inside = {"mean_speed": 1.2, "flight_fraction": 0.0, "double_support_fraction": 0.2,
              "stance_fraction": 0.6, "step_time": 0.55, "peak_grf_bw": 1.2,
              "stance_knee_flexion": 0.3, "swing_knee_flexion": 1.1}
    assert M.walk_violation(inside) == 0.0 and M.is_walk(inside)
    run = dict(inside, flight_fraction=0.42, peak_grf_bw=3.3)
    assert M.walk_violation(run) == pytest.approx((0.42 - 0.02) / 0.02 + (3.3 - 1.5) / 0.2)
    assert not M.is_walk(run)
    assert M.walk_violation(dict(inside, step_time=None)) == 5.0


def test_gait_report_is_summarised_and_printed_beside_the_human_values():
    td = gait_td()
    td["com_vel"][..., 0] = 1.2
    result = M.summarise(td, steps=30)
    for k in M.GAIT_KEYS:
        assert k in result["summary"] and k in result["episodes"][0]
    assert result["summary"]["double_support_fraction"] == pytest.approx(0.2, abs=0.01)
    text = reports.format_gait_report(result["summary"])
    assert "double_support_fraction" in text and "0.2-0.24" in text and "BW" in text
