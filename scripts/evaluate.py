"""Evaluate a B4LC controller over batched episodes and print the paper's Table I.

    python scripts/evaluate.py controller=optimized task=walk episodes=30
    python scripts/evaluate.py task=rough episodes=30 checkpoint=checkpoints/cfv_rough.pt

Episode i runs robot i of one batched env, seeded ``seed + i``; it ends at a fall, at ``steps``
walking steps (success) or after ``time_limit`` s. Table I compares ``baseline`` ("before",
default hand_tuned) with ``controller`` ("after") on the same seeds and CFV setting. Metric
definitions: ``b4lc_torch.fitness``; the logic: ``b4lc_torch.evaluation``.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import hydra
from hydra.utils import to_absolute_path
from omegaconf import DictConfig

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from b4lc_torch import evaluation as E  # noqa: E402
from b4lc_torch.cli import cfv_argument, preset_argument, preset_path, route_controller_override  # noqa: E402

SHIPPED_CFV = Path(__file__).resolve().parents[1] / "checkpoints" / "cfv_rough.pt"


def evaluate(name: str, cfg: DictConfig, cfv: str | None):
    from b4lc_torch.checkpoints import CheckpointError
    from b4lc_torch.control.presets import load_controller

    try:
        controller = load_controller(name, cfv=cfv, compile=cfg.compile)
        rough = {} if cfg.task != "rough" or cfg.density is None else {"density": cfg.density}
        td = E.run_episodes(controller, task=cfg.task, episodes=cfg.episodes, seed=cfg.seed,
                            steps=cfg.steps, time_limit=cfg.time_limit,
                            max_height=cfg.max_height if cfg.task == "rough" else None, **rough)
    except (ValueError, FileNotFoundError, CheckpointError) as e:
        print("error: " + " ".join(str(e).split()), file=sys.stderr)
        sys.exit(2)
    return controller, E.summarise(td, seed=cfg.seed, steps=cfg.steps, v_ref=controller.v_ref)


@hydra.main(config_path="../configs", config_name="evaluate", version_base=None)
def main(cfg: DictConfig) -> None:
    shipped = str(SHIPPED_CFV) if cfg.task == "rough" and SHIPPED_CFV.is_file() else None
    name, cfv = preset_argument(cfg), cfv_argument(cfg, default=shipped)
    controller, result = evaluate(name, cfg, cfv)
    kind = cfv or controller.config["cfv"]["kind"]
    print(f"{cfg.task}: {cfg.episodes} episodes, controller {name}, cfv {kind}")
    print(E.format_table(result))
    print(E.format_gait_report(result["summary"]))
    out = dict(result)
    if cfg.baseline:
        base_name = preset_path(cfg.baseline)
        _, before = evaluate(base_name, cfg, cfv)
        rows = E.table1_comparison(before, result)
        print(f"\nbaseline {base_name}: success rate {before['summary']['success_rate']:.2f}")
        print(E.format_table1(rows, (Path(base_name).stem, Path(name).stem)))
        out.update(baseline={"controller": base_name, **before}, table1=rows)
    if cfg.output:
        path = to_absolute_path(cfg.output)
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as f:
            json.dump(out, f, indent=2, allow_nan=False)
        print(f"wrote {path}")
        if cfg.baseline:
            csv_path = str(Path(path).with_suffix(".csv"))
            E.write_table1_csv(out["table1"], csv_path, (Path(base_name).stem, Path(name).stem))
            print(f"wrote {csv_path}")


if __name__ == "__main__":
    sys.argv = sys.argv[:1] + route_controller_override(sys.argv[1:])
    main()
