"""Draw Figs. 8-10 of the paper from batched rollouts of a B4LC controller (and optionally a
second one to compare with in Fig. 8).

    python scripts/figures.py task=walk episodes=4 controller=optimized compare=hand_tuned figs=[8]
    python scripts/figures.py task=rough cfv=checkpoints/cfv_rough.pt controller=optimized figs=[9,10]

Writes ``fig8_gait_cycle.png`` (sagittal ankle / hip torques over a normalised gait cycle),
``fig9_pelvis_height.png`` (pelvis height with the stance phases) and
``fig10_xcom_correction.png`` (ΔXcom and the ankle torques) into ``out_dir``. Figs. 9 and 10 show
robot ``robot`` of the ``controller`` run. Plotting: ``b4lc_torch.plots``.
"""
from __future__ import annotations

import os
import sys

import hydra
from hydra.utils import to_absolute_path
from omegaconf import DictConfig

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from b4lc_torch.cli import (  # noqa: E402
    check_overrides, cfv_argument, preset_argument, remove_run_dir_on_error, route_controller_override)
from b4lc_torch.evaluation import run_episodes  # noqa: E402


@hydra.main(config_path="../configs", config_name="figures", version_base=None)
@remove_run_dir_on_error
def main(cfg: DictConfig) -> None:
    from b4lc_torch import plots
    from b4lc_torch.control import load_controller

    try:
        names = [preset_argument(cfg)]
        if cfg.compare:
            names.append(preset_argument(cfg, "compare"))
        cfv = cfv_argument(cfg)
        figs = {int(f) for f in cfg.figs}
        if not figs or not figs <= {8, 9, 10}:
            raise ValueError(f"figs must be a non-empty subset of [8, 9, 10], got {list(cfg.figs)}")
        # fail fast on bad presets
        controllers = [load_controller(n, cfv=cfv, compile=cfg.compile) for n in names]
        if int(cfg.robot) < 0 or int(cfg.robot) >= int(cfg.episodes):
            raise ValueError(f"robot must be in [0, episodes), got {cfg.robot}")
        runs = {}
        for name, controller in zip(names, controllers):
            label = os.path.splitext(os.path.basename(name))[0]
            runs[label] = run_episodes(controller, task=cfg.task, episodes=cfg.episodes, seed=cfg.seed,
                                       steps=cfg.steps, time_limit=cfg.time_limit,
                                       max_height=cfg.max_height if cfg.task == "rough" else None,
                                       progress=f"{label}, robots {cfg.seed}-{cfg.seed + cfg.episodes - 1}")
    except (ValueError, FileNotFoundError) as e:  # CheckpointError is a ValueError
        print("error: " + " ".join(str(e).split()), file=sys.stderr)
        sys.exit(2)
    out_dir = to_absolute_path(str(cfg.out_dir))
    first = next(iter(runs.values()))
    paths = []
    if 8 in figs:
        paths.append(plots.plot_gait_cycle_torques(runs, os.path.join(out_dir, plots.FIG8)))
    if 9 in figs:
        paths.append(plots.plot_pelvis_height(first, os.path.join(out_dir, plots.FIG9), robot=int(cfg.robot)))
    if 10 in figs:
        paths.append(plots.plot_xcom_correction(first, os.path.join(out_dir, plots.FIG10), robot=int(cfg.robot)))
    for p in paths:
        print(f"wrote {p}")


if __name__ == "__main__":
    check_overrides("figures", sys.argv[1:])
    sys.argv = sys.argv[:1] + route_controller_override(sys.argv[1:])
    main()
