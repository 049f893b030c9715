"""Headless videos of a controller walking: MuJoCo offscreen rendering (EGL or OSMesa)."""
from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import step_mdp

from b4lc_torch.envs import make_env


def render_episode(controller, task: str = "walk", seed: int = 0, seconds: float = 8.0,
                   fps: int = 25, width: int = 480, height: int = 360, camera: str = "side",
                   **task_kwargs) -> list[np.ndarray]:
    """Frames (RGB ``[H, W, 3]`` uint8) of one episode of ``controller`` at ``fps``.

    The episode stops early at a fall or at the task's step limit; the last frame shows it.
    """
    env = TransformedEnv(make_env(task, num_envs=1, seed=seed, **task_kwargs), controller.make_primer())
    physics = env.base_env.physics[0]
    every = max(1, round(1.0 / (fps * env.base_env.control_timestep)))
    frames, td = [], env.reset()
    with torch.no_grad():
        for k in range(round(seconds / env.base_env.control_timestep)):
            td = env.step(controller(td))
            if k % every == 0:
                frames.append(physics.render(height, width, camera_id=camera))
            if td.get(("next", "done")).any():
                frames.append(physics.render(height, width, camera_id=camera))
                break
            td = step_mdp(td)
    env.close()
    return frames


def save_video(frames: list[np.ndarray], path: str, fps: int = 25) -> None:
    """Writes ``frames`` as a GIF or MP4 (by extension; MP4 needs imageio-ffmpeg)."""
    if str(path).endswith(".gif"):
        imageio.mimsave(path, frames, duration=1.0 / fps, loop=0)
    else:
        imageio.mimsave(path, frames, fps=fps)


def frame_strip(frames: list[np.ndarray], n: int = 8) -> np.ndarray:
    """``n`` evenly spaced frames side by side, for a README figure."""
    idx = np.linspace(0, len(frames) - 1, n).round().astype(int)
    return np.concatenate([frames[i] for i in idx], axis=1)
