"""Closed loop in the real env: every shipped preset walks on flat ground with its own CFV setting."""
import pytest
import torch

from b4lc_torch import evaluation as E
from b4lc_torch.control import load_controller
from b4lc_torch.control.presets import preset_names
from b4lc_torch.metrics.summary import summarise

DEFAULT = "hand_tuned"


@pytest.mark.parametrize("preset", preset_names())
def test_shipped_preset_walks_ten_steps_on_flat_ground(preset):
    td = E.run_episodes(load_controller(preset, compile=False), "walk", episodes=2, seed=7,
                        steps=10, time_limit=12.0)
    result = summarise(td, seed=7, steps=10)
    assert result["summary"]["success_rate"] == 1.0, [(e["steps"], e["fell"]) for e in result["episodes"]]
    assert torch.isfinite(td["action"]).all()
