"""Trainers of the paper's learning unit: PSO of the motor patterns (:mod:`.pso`, Fig. 6) and
EM-RL of the CFV reflexes (:mod:`.emrl`, Fig. 7); beside them, PPO of the CFV reflexes with stock
TorchRL parts (:mod:`.ppo`). EM-RL and PPO share the CFV problem (:mod:`.cfv_problem`); all three
share the run skeleton (:mod:`.base`) and take their settings from the dataclasses of
:mod:`.settings`. Entry point: ``scripts/train.py`` (Hydra).

:func:`make_trainer` / :func:`train` pick the trainer by ``cfg.trainer.name``. Importing this
package stores the settings schemas in Hydra's ConfigStore (:func:`.settings.register_configs`),
which ``configs/trainer/*.yaml`` name in their ``defaults``.
"""
from __future__ import annotations

import importlib
from typing import Any

from b4lc_torch.trainers.settings import SETTINGS, ConfigError, register_configs

__all__ = ["ConfigError", "TRAINER_NAMES", "make_trainer", "register_configs", "train"]

TRAINER_NAMES = tuple(SETTINGS)
_CLASSES = {"pso": "PSOTrainer", "emrl": "EMRLTrainer", "ppo": "PPOTrainer"}

register_configs()


def make_trainer(cfg: Any):
    """The trainer named by ``cfg.trainer.name`` (settings checked, nothing simulated yet)."""
    try:
        name = cfg["trainer"]["name"]
    except (KeyError, TypeError):
        raise ConfigError(f"trainer.name: missing (expected one of {list(TRAINER_NAMES)})") from None
    if name not in _CLASSES:
        raise ConfigError(f"trainer.name: must be one of {list(TRAINER_NAMES)}, got {name!r}")
    module = importlib.import_module(f"b4lc_torch.trainers.{name}")
    return getattr(module, _CLASSES[name])(cfg)


def train(cfg: Any) -> dict:
    """Build the trainer of ``cfg`` and run it to the end; returns its summary dict."""
    return make_trainer(cfg).train()
