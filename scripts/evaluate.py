"""Evaluate a B4LC controller over batched episodes and report the Table I metrics.

    python scripts/evaluate.py task=rough episodes=30 controller=hand_tuned cfv=pi output=eval.json

Episode i runs robot i of one batched env, seeded ``seed + i``; it ends at a fall, at ``steps``
walking steps (success) or after ``time_limit`` s. Metric definitions: ``b4lc_torch.fitness``;
the logic: ``b4lc_torch.evaluation`` (``run_episodes``, ``summarise``).
"""
from __future__ import annotations

import json
import os
import sys

import hydra
from hydra.utils import to_absolute_path
from omegaconf import DictConfig

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from b4lc_torch.cli import preset_argument, route_controller_override  # noqa: E402
from b4lc_torch.evaluation import format_table, run_episodes, summarise  # noqa: E402


@hydra.main(config_path="../configs", config_name="evaluate", version_base=None)
def main(cfg: DictConfig) -> None:
    try:
        from b4lc_torch.control.presets import load_controller

        name = preset_argument(cfg)
        controller = load_controller(name, cfv=cfg.cfv)
        td = run_episodes(controller, task=cfg.task, episodes=cfg.episodes, seed=cfg.seed,
                          steps=cfg.steps, time_limit=cfg.time_limit,
                          max_height=cfg.max_height if cfg.task == "rough" else None)
    except (ValueError, FileNotFoundError) as e:
        print("error: " + " ".join(str(e).split()), file=sys.stderr)
        sys.exit(2)
    result = summarise(td, seed=cfg.seed, steps=cfg.steps, v_ref=controller.v_ref)
    print(f"{cfg.task}: {cfg.episodes} episodes, controller {name}, "
          f"cfv {cfg.cfv or controller.config['cfv']['kind']}")
    print(format_table(result))
    if cfg.output:
        path = to_absolute_path(cfg.output)
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as f:
            json.dump(result, f, indent=2, allow_nan=False)
        print(f"wrote {path}")


if __name__ == "__main__":
    sys.argv = sys.argv[:1] + route_controller_override(sys.argv[1:])
    main()
