"""B4LC, the Bio-inspired Behavior-Based Bipedal Locomotion Control hierarchy (paper Fig. 1)."""
from b4lc_torch.control.controller import B4LC, STATE, UNITS, load_controller
from b4lc_torch.control.motor_patterns import PARAM_NAMES, MotorPatterns, sigmoid_pattern
from b4lc_torch.control.presets import load_config, preset_names

__all__ = ["B4LC", "STATE", "UNITS", "PARAM_NAMES", "MotorPatterns", "sigmoid_pattern",
           "load_config", "load_controller", "preset_names"]
