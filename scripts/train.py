"""Train the B4LC learning unit (Hydra): PSO of the motor patterns or EM-RL of the CFV reflexes.

    python scripts/train.py                                   # trainer=pso (configs/trainer/pso.yaml)
    python scripts/train.py trainer=emrl                      # configs/trainer/emrl.yaml
    python scripts/train.py trainer=ppo                       # configs/trainer/ppo.yaml (torchrl ClipPPOLoss)
    python scripts/train.py experiment=emrl_rough9cm          # the recipe of checkpoints/cfv_rough.pt
    python scripts/train.py trainer=pso seed=1 trainer.iterations=50 run_dir=outputs/pso_try
    python scripts/train.py trainer=pso resume=true           # continue <run_dir>/checkpoint.pt
    python scripts/train.py trainer=pso trainer.export_preset=b4lc_torch/presets/optimized.yaml

Writes to ``run_dir`` (default ``outputs/<trainer>/seed<seed>``): CSV logs, ``checkpoint.pt``
(every iteration, atomic), TorchRL logger files under ``logs/``, the figure (Fig. 6 / Fig. 7),
and for PSO the optimized controller preset ``optimized.yaml``. The trainer defaults are the
paper's protocol (``b4lc_torch/trainers/settings.py``); ``experiment=<name>`` overlays
``configs/experiment/<name>.yaml``, and the checkpoint's ``config.experiment`` records it. An
unknown key or a value of the wrong type stops Hydra while it composes the config; any other bad
setting stops the run before any simulation with ``config error: <key>: ...`` (exit status 2).
"""
from __future__ import annotations

import shlex
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from b4lc_torch.trainers import register_configs  # noqa: E402  (the trainer schemas, before Hydra composes)

register_configs()


@hydra.main(config_path="../configs", config_name="train", version_base=None)
def main(cfg: DictConfig) -> None:
    from b4lc_torch.checkpoints import CheckpointError
    from b4lc_torch.trainers import ConfigError, make_trainer
    from b4lc_torch.trainers.base import Interrupted

    cfg.experiment = HydraConfig.get().runtime.choices.get("experiment")
    try:
        trainer = make_trainer(cfg)
    except (ConfigError, CheckpointError) as err:
        print(f"config error: {err}", file=sys.stderr)
        sys.exit(2)
    try:
        summary = trainer.train()
    except Interrupted as stop:
        again = " ".join(shlex.quote(a) for a in sys.argv[1:] if not a.startswith(("resume=", "overwrite=")))
        print(f"{stop}; continue with: {sys.executable} {sys.argv[0]} {again} resume=true".replace("  ", " "),
              file=sys.stderr)
        sys.exit(130)
    for key in ("best_fitness", "best_return", "preset", "figure", "checkpoint"):
        if key in summary:
            value = summary[key]
            print(f"{key}: {value.item() if hasattr(value, 'item') else value}")


if __name__ == "__main__":
    from b4lc_torch.cli import check_overrides

    check_overrides("train", sys.argv[1:])
    main()
