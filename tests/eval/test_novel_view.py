"""The novel-view benchmark: the arcball protocol on synthetic scenes, the recorded cameras on RGB-D."""

from __future__ import annotations

import pytest
from paths import DATA

from gsdit.errors import InputError
from gsdit.eval.novel_view import eval_novel_view
from gsdit.eval.report import NovelViewReport

SIZE = 48


def test_novel_view_synth_protocol():
    rep = eval_novel_view("synth", num_videos=1, frames=4, size=SIZE)
    assert isinstance(rep, NovelViewReport)
    assert len(rep.runs) == 8 and rep.protocol["directions"][0] == "left"
    assert rep.summary["last_frame"]["lpips"] == "unavailable" or isinstance(
        rep.summary["last_frame"]["lpips"], float
    )
    assert rep.lpips == "available" or rep.lpips.startswith("unavailable: ")
    curves = rep.curves
    assert len(curves["psnr"]) == 4 and curves["coverage"][0] > 0.99  # frame 0: the source camera
    assert min(curves["coverage"]) < curves["coverage"][0]  # the arcball leaves the source view
    # frame 0 and the last frame are at the identity: the true novel view is the original frame there
    for run in rep.runs:
        assert run["per_frame"][-1]["psnr"] == pytest.approx(run["last_frame"]["psnr"])
    # 0 degrees: every direction is the source camera, all directions agree
    rep0 = eval_novel_view("synth", num_videos=1, frames=3, size=SIZE, degrees=0.0)
    psnrs = [r["mean_over_frames"]["psnr"] for r in rep0.runs]
    assert max(psnrs) - min(psnrs) < 1e-9 and min(rep0.curves["coverage"]) > 0.99


def test_novel_view_rgbd():
    if not (DATA / "rgbd-7scenes").is_dir():
        pytest.skip(f"real RGB-D data not found at {DATA / 'rgbd-7scenes'}")
    rep = eval_novel_view("rgbd", rgbd_frames=9, rgbd_stride=4)
    c = rep.curves
    assert c["frame"] == [0, 4, 8] and rep.runs is None
    assert c["coverage"][0] > 0.8 and c["psnr_covered"][0] > c["psnr_covered"][2] - 1.0
    assert c["psnr_covered"][0] > 20  # frame 0 rendered into its own camera


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"data": "kitti"}, "--data"),
        ({"field": "mesh"}, "--field"),
        ({"field": "tracks", "tracks_method": "raft"}, "--tracks"),
        ({"degrees": float("nan")}, "--degrees"),
        ({"backend": "vulkan"}, "--backend"),
        ({"frames": 1}, "--frames"),
        ({"size": 4}, "--size"),
        ({"num_videos": 0}, "--videos"),
        ({"path": "x"}, "takes no PATH"),
        ({"data": "rgbd", "rgbd_stride": 0}, "--stride"),
        ({"data": "rgbd", "rgbd_frames": 0}, "--frames"),
    ],
)
def test_novel_view_argument_checks(kwargs, needle):
    with pytest.raises(InputError, match=needle):
        eval_novel_view(**kwargs)


def test_novel_view_synth_with_references_from_the_cli(tmp_path, capsys):
    import json

    from cli_run import run

    out = tmp_path / "nv.json"
    argv = ["eval", "novel-view", "--data", "synth", "--videos", "1", "--frames", "8", "--size", "64"]
    code, _, err = run([*argv, "--references", "2", "--json", out], capsys)
    assert code == 0, err
    rep = json.loads(out.read_text())
    assert rep["protocol"]["field"] == "multi-reference (2)" and rep["protocol"]["tracks"] == "gt"
    assert all(r["references"] == [0, 7] for r in rep["runs"]) and len(rep["runs"]) == 8
    assert rep["curves"]["coverage"][0] > 0.99  # frame 0: the source camera
    code, _, err = run([*argv, "--references", "nope", "--json", tmp_path / "bad.json"], capsys)
    assert code == 2 and "--references" in err and not (tmp_path / "bad.json").exists()
