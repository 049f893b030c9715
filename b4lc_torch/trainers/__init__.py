"""Trainers of the paper's learning unit: PSO of the motor patterns (:mod:`.pso`, Fig. 6) and
EM-RL of the CFV reflexes (:mod:`.emrl`, Fig. 7); beside them, PPO of the CFV reflexes with stock
TorchRL parts (:mod:`.ppo`). Entry point: ``scripts/train.py`` (Hydra).

:func:`make_trainer` / :func:`train` pick the trainer by ``cfg.trainer.name``.
"""
from __future__ import annotations

from typing import Any

from b4lc_torch.trainers.base import ConfigError

__all__ = ["ConfigError", "TRAINER_NAMES", "make_trainer", "train"]

TRAINER_NAMES = ("pso", "emrl", "ppo")


def make_trainer(cfg: Any):
    """The trainer named by ``cfg.trainer.name`` (settings checked, nothing simulated yet)."""
    try:
        name = cfg["trainer"]["name"]
    except (KeyError, TypeError):
        raise ConfigError(f"trainer.name: missing (expected one of {list(TRAINER_NAMES)})") from None
    if name == "pso":
        from b4lc_torch.trainers.pso import PSOTrainer

        return PSOTrainer(cfg)
    if name == "emrl":
        from b4lc_torch.trainers.emrl import EMRLTrainer

        return EMRLTrainer(cfg)
    if name == "ppo":
        from b4lc_torch.trainers.ppo import PPOTrainer

        return PPOTrainer(cfg)
    raise ConfigError(f"trainer.name: must be one of {list(TRAINER_NAMES)}, got {name!r}")


def train(cfg: Any) -> dict:
    """Build the trainer of ``cfg`` and run it to the end; returns its summary dict."""
    return make_trainer(cfg).train()
