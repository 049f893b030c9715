"""Headless videos of a controller walking: MuJoCo offscreen rendering (EGL or OSMesa)."""
from __future__ import annotations

import imageio.v2 as imageio
import numpy as np

from b4lc_torch.rollout import rollout_batch
from suites.biped import DEFAULT_TIME_LIMIT


def render_episode(controller, task: str = "walk", seed: int = 0, seconds: float = 8.0,
                   fps: int = 25, width: int = 480, height: int = 360, camera: str = "side",
                   progress: bool = False, **task_kwargs) -> list[np.ndarray]:
    """Frames (RGB ``[H, W, 3]`` uint8) of one episode of ``controller`` at ``fps``: the closed
    loop of :func:`~b4lc_torch.rollout.rollout_batch` with one robot, rendered every
    ``1 / fps`` s. The episode stops early at a fall or at the task's step limit; the last frame
    shows it. ``progress``: a tqdm bar over the frames."""
    from tqdm.auto import tqdm

    every = max(1, round(1.0 / (fps * controller.dt)))
    steps = round(seconds / controller.dt)
    frames = []
    bar = tqdm(total=-(-steps // every), desc="frames", unit="frame", disable=not progress, dynamic_ncols=True)

    def capture(env, td):
        k = capture.steps
        capture.steps += 1
        if k % every == 0 or bool(td.get(("next", "done")).any()):
            frames.append(env.physics[0].render(height, width, camera_id=camera))
            bar.update(1)

    capture.steps = 0
    try:
        rollout_batch(controller, task, 1, seed, time_limit=DEFAULT_TIME_LIMIT, max_steps=steps, keys=(),
                      on_step=capture, **task_kwargs)
    finally:
        bar.close()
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
