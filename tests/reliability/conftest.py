"""Small user-like inputs for the reliability cases (written once per session)."""

import numpy as np
import pytest

from gsdit.io.video import write_video
from gsdit.synth import make_scene, render_scene


@pytest.fixture(scope="session")
def user_clip(tmp_path_factory):
    """A 9-frame 48x64 clip as a user has it: clip.mp4, depth.npy, and a frames/ folder of PNGs."""
    import cv2

    d = tmp_path_factory.mktemp("user")
    scene = make_scene(seed=5, num_frames=9, height=48, width=64)
    r = render_scene(scene)
    write_video(d / "clip.mp4", r.rgb, fps=8, crf=12)
    np.save(d / "depth.npy", r.depth)
    (d / "frames").mkdir()
    for t in range(9):
        cv2.imwrite(str(d / "frames" / f"{t:05d}.png"), r.rgb[t, :, :, ::-1])
    return d
