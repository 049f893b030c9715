"""Headless rendering (EGL / OSMesa): frames of a short episode are real pictures."""
import numpy as np

from b4lc_torch.control import load_controller
from b4lc_torch.render import frame_strip, render_episode, save_video


def test_render_episode_frames_are_not_blank(tmp_path):
    frames = render_episode(load_controller("hand_tuned"), "walk", seed=0, seconds=0.2, fps=25,
                            width=160, height=120)
    assert len(frames) >= 3
    for f in frames:
        assert f.shape == (120, 160, 3) and f.dtype == np.uint8
        assert f.std() > 10, "a blank (single-colour) frame"
    # The robot is in the picture: the centre column differs from the image border.
    centre, border = frames[0][:, 70:90].astype(float), frames[0][:, :20].astype(float)
    assert np.abs(centre.mean(0) - border.mean(0)).max() > 5
    gif = tmp_path / "walk.gif"
    save_video(frames, str(gif))
    assert gif.stat().st_size > 1000
    assert frame_strip(frames, n=3).shape == (120, 480, 3)
