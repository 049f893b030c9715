"""Render one episode of a B4LC controller to a GIF/MP4, headless.

    python scripts/render.py task=rough controller=hand_tuned seconds=10 output=docs/rough.gif
    python scripts/render.py task=rough checkpoint=checkpoints/cfv_rough.pt output=docs/rough.gif
"""
from __future__ import annotations

import os
import sys

import hydra
import imageio.v2 as imageio
from hydra.utils import to_absolute_path
from omegaconf import DictConfig

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from b4lc_torch.cli import (  # noqa: E402
    check_overrides, cfv_argument, ground_kwargs, preset_argument, remove_run_dir_on_error,
    route_controller_override)


@hydra.main(config_path="../configs", config_name="render", version_base=None)
@remove_run_dir_on_error
def main(cfg: DictConfig) -> None:
    from b4lc_torch.control import load_controller
    from b4lc_torch.render import frame_strip, render_episode, save_video

    try:
        controller = load_controller(preset_argument(cfg), cfv=cfv_argument(cfg), compile=cfg.compile)
    except (ValueError, FileNotFoundError) as e:
        print("error: " + " ".join(str(e).split()), file=sys.stderr)
        sys.exit(2)
    frames = render_episode(controller, cfg.task, cfg.seed, cfg.seconds, cfg.fps, cfg.width,
                            cfg.height, cfg.camera, progress=True, **ground_kwargs(cfg))
    out = to_absolute_path(cfg.output)
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    save_video(frames, out, cfg.fps)
    print(f"wrote {out} ({len(frames)} frames)")
    if cfg.strip:
        imageio.imwrite(to_absolute_path(cfg.strip), frame_strip(frames))
        print(f"wrote {to_absolute_path(cfg.strip)}")


if __name__ == "__main__":
    check_overrides("render", sys.argv[1:])
    sys.argv = sys.argv[:1] + route_controller_override(sys.argv[1:])
    main()
