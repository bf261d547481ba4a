"""Real-data check: lift frame 0 of the 7-Scenes RGB-D recording and render it into real later cameras."""

import numpy as np
import pytest
from paths import DATA as SHARED_DATA

from gsdit.camera import Trajectory
from gsdit.eval.image import psnr
from gsdit.field import from_reference_frame, render_field
from gsdit.io.rgbd import load_rgbd_folder

DATA = SHARED_DATA / "rgbd-7scenes"


@pytest.mark.skipif(not DATA.exists(), reason="../shared/data/rgbd-7scenes not present")
def test_frame0_rendered_into_frame20_matches_the_real_image():
    clip = load_rgbd_folder(DATA, max_frames=21)
    field = from_reference_frame(clip.frames, clip.depth, clip.K, clip.c2w, reference=0)
    # Global mode: the real camera of every frame; only frame 20 is rendered (time 20).
    traj = Trajectory(c2w=clip.c2w[[20]], time=np.array([20.0]), mode="global", name="frame20")
    video = render_field(field, traj, src_c2w=clip.c2w)
    covered = video.alpha[0] > 0.5
    coverage = float(covered.mean())
    value = psnr(video.rgb[0], clip.frames[20] / 255.0, mask=covered)
    assert coverage >= 0.8, coverage
    assert value >= 22.0, value
    # The camera really moved: frame 0's image is a much worse match for frame 20 than the render.
    assert psnr(clip.frames[0] / 255.0, clip.frames[20] / 255.0, mask=covered) < value - 3
