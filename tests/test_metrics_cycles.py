"""Heel strikes and gait cycles (:mod:`b4lc_torch.metrics.cycles`) on hand-built rollouts."""
import pytest
import torch

from b4lc_torch import metrics as M
from tests.metrics_rollouts import end_at, make_td, set_heel_strikes


def test_gait_cycles_from_phase_transitions():
    td = make_td(B=2, T=60)
    set_heel_strikes(td, 0, 0, [10, 30, 50])
    set_heel_strikes(td, 0, 1, [20, 40])
    set_heel_strikes(td, 1, 0, [10, 30, 50])
    end_at(td, 1, 35)                          # robot 1: the strike at 50 is after the fall
    cyc = M.gait_cycles(td)
    assert [c.tolist() for c in cyc[0]] == [[10, 30, 50], [20, 40]]
    assert [c.tolist() for c in cyc[1]] == [[10, 30], []]
    assert M.cycle_bounds(td)[0] == [(10, 30, 0), (20, 40, 1), (30, 50, 0)]


def test_normalised_cycle_resamples_onto_phase():
    td = make_td(B=2, T=60)
    set_heel_strikes(td, 0, 0, [10, 30, 50])
    set_heel_strikes(td, 0, 1, [20, 40])
    t = torch.arange(60.0)
    per_leg = torch.stack([t, -t], -1).expand(2, 60, 2)
    out = M.normalised_cycle(td, lambda _: per_leg, n_points=11, legs=(0,))
    assert out["phase"].tolist() == pytest.approx([10.0 * i for i in range(11)])
    assert out["cycles"][0].shape == (2, 11) and out["cycles"][1].shape == (0, 11)
    torch.testing.assert_close(out["cycles"][0][0], torch.linspace(10, 30, 11))
    torch.testing.assert_close(out["mean"][0], torch.linspace(20, 40, 11))
    torch.testing.assert_close(out["min"][0], torch.linspace(10, 30, 11))
    torch.testing.assert_close(out["max"][0], torch.linspace(30, 50, 11))
    assert torch.isnan(out["mean"][1]).all()
    both = M.normalised_cycle(td, lambda _: per_leg, n_points=11)   # leg 1 uses column 1
    assert both["cycles"][0].shape == (3, 11)
    torch.testing.assert_close(both["cycles"][0][1], -torch.linspace(20, 40, 11))
    scalar = M.normalised_cycle(td, ("b4lc", "delta_xcom"), n_points=5)
    assert scalar["pooled"]["mean"].shape == (5,)
