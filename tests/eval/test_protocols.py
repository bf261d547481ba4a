"""Benchmark runners: an oracle scores perfectly through the whole protocol, the baselines rank as they
must, the file readers' paths work, reports (JSON + PNG + table) and the CLI."""

from __future__ import annotations

import io
import json
import pickle

import numpy as np
import pytest
import typer
from paths import DATA
from PIL import Image
from rich.console import Console
from typer.testing import CliRunner

from gsdit.cli.eval import eval_app
from gsdit.errors import InputError
from gsdit.eval.protocols import (
    eval_novel_view,
    eval_tracking,
    evaluate_video,
    novel_view_table,
    rgbd_videos,
    sample_dense_queries,
    synth_videos,
    tracking_table,
    write_report,
)
from gsdit.eval.rgbd_gt import rgbd_tracks
from gsdit.synth.dataset import sequence_scene
from gsdit.synth.groundtruth import dense_tracks
from gsdit.tracking import api

FRAMES, SIZE = 6, 48
OFFICIAL = {
    "average_jaccard",
    "average_pts_within_thresh",
    "occlusion_accuracy",
    "jaccard_1",
    "pts_within_16",
}


class _Oracle:
    def __init__(self, tracks):
        self.tracks = tracks

    def track(self, query_frame):
        assert query_frame == self.tracks.query_frame
        return self.tracks


def _table_text(table) -> str:
    con = Console(file=io.StringIO(), width=160)
    con.print(table)
    return con.file.getvalue()


def test_queries_are_a_fixed_subset_of_valid_pixels():
    valid = np.zeros((10, 12), bool)
    valid[2:8, 3:9] = True
    a = sample_dense_queries(valid, 20, seed=4)
    np.testing.assert_array_equal(a, sample_dense_queries(valid, 20, seed=4))
    assert len(np.unique(a, axis=0)) == 20 and valid[a[:, 0], a[:, 1]].all()
    assert not np.array_equal(a, sample_dense_queries(valid, 20, seed=5))
    assert len(sample_dense_queries(valid, 1000, seed=4)) == 36


def test_oracle_is_perfect_and_dis_beats_init_on_synth(monkeypatch):
    video = next(synth_videos((0,), frames=FRAMES, size=SIZE, num_queries=200))
    scene, _ = sequence_scene(0, FRAMES, SIZE, SIZE)
    gt = dense_tracks(scene, 0)
    monkeypatch.setitem(api._METHODS, "oracle", api._Method(lambda *a, **k: _Oracle(gt), "test oracle"))
    r = evaluate_video(video, "oracle")
    for g in ("tapvid", "tapvid3d", "tapvid3d_unscaled"):
        assert OFFICIAL <= set(r[g])
        assert r[g]["average_jaccard"] == pytest.approx(1.0)
        assert r[g]["occlusion_accuracy"] == pytest.approx(1.0)
    dis, init = evaluate_video(video, "dis"), evaluate_video(video, "init")
    assert dis["tapvid"]["average_jaccard"] > init["tapvid"]["average_jaccard"]
    assert init["tapvid"]["average_jaccard"] < 0.95


def test_rgbd_runner_with_an_oracle(monkeypatch):
    if not (DATA / "rgbd-7scenes").is_dir():
        pytest.skip(f"real RGB-D data not found at {DATA / 'rgbd-7scenes'}")
    video = next(rgbd_videos(clip_frames=4, num_clips=1, num_queries=300))
    from gsdit.io.rgbd import load_rgbd_folder

    clip = load_rgbd_folder(DATA / "rgbd-7scenes", max_frames=4)
    gt = rgbd_tracks(clip.depth, clip.K, clip.c2w, 0).tracks
    monkeypatch.setitem(api._METHODS, "oracle", api._Method(lambda *a, **k: _Oracle(gt), "test oracle"))
    r = evaluate_video(video, "oracle")
    assert r["tapvid"]["average_jaccard"] == pytest.approx(1.0)
    assert r["tapvid3d"]["average_jaccard"] == pytest.approx(1.0)
    assert video.frames.shape == (4, 480, 640, 3) and np.all(
        video.depth[0][video.query_xy[:, 1].astype(int), video.query_xy[:, 0].astype(int)] > 0
    )


def test_tracking_report_json_plot_and_table(tmp_path):
    rep = eval_tracking("init", "synth", num_videos=2, num_queries=64, frames=FRAMES, size=SIZE)
    assert [v["name"] for v in rep["videos"]] == ["synth-0", "synth-1"]
    assert OFFICIAL <= set(rep["metrics"]["tapvid"]) and OFFICIAL <= set(rep["metrics"]["tapvid3d"])
    mean = np.mean([v["tapvid"]["average_jaccard"] for v in rep["videos"]])
    assert rep["metrics"]["tapvid"]["average_jaccard"] == pytest.approx(mean)
    png = write_report(rep, tmp_path / "r.json")
    back = json.loads((tmp_path / "r.json").read_text())
    assert back["metrics"]["tapvid"]["average_jaccard"] == pytest.approx(mean) and back["plot"] == "r.png"
    assert png.exists() and Image.open(png).size[0] > 400
    text = _table_text(tracking_table(rep))
    assert "synth-1" in text and "2D AJ" in text and "3D APD" in text
    with pytest.raises(InputError, match="unknown --method"):
        eval_tracking("nope", "synth")
    with pytest.raises(InputError, match="--data must be one of"):
        eval_tracking("init", "kinetics")
    with pytest.raises(InputError, match="needs PATH"):
        eval_tracking("init", "tapvid")


def test_tapvid_and_tapvid3d_files(tmp_path):
    # A static video: zero motion is the exact answer, so init must score perfectly on both readers.
    T, h, w, n = 5, 32, 40, 6
    rng = np.random.default_rng(0)
    video = (rng.random((T, h, w, 3)) * 255).astype(np.uint8)
    pts = np.repeat(rng.uniform(0.1, 0.9, (n, 1, 2)), T, axis=1)
    occ = np.zeros((n, T), bool)
    with open(tmp_path / "tiny.pkl", "wb") as f:
        pickle.dump({"v0": {"video": video, "points": pts, "occluded": occ}}, f)
    rep = eval_tracking("init", "tapvid", tmp_path / "tiny.pkl")
    assert rep["metrics"]["tapvid"]["average_jaccard"] == pytest.approx(1.0)
    assert "tapvid3d" not in rep["metrics"]

    fx = 30.0
    xy = rng.uniform(5, 35, (n, 2))
    z = 2.0  # a fronto-parallel plane: constant-depth 3D points are right up to the global (median) scale
    X = np.stack([(xy[:, 0] - 20) / fx * z, (xy[:, 1] - 16) / fx * z, np.full(n, z)], -1)
    jpegs = []
    for frame in video:
        b = io.BytesIO()
        Image.fromarray(frame).save(b, format="JPEG")
        jpegs.append(b.getvalue())
    np.savez(
        tmp_path / "clip.npz",
        images_jpeg_bytes=np.array(jpegs, dtype=object),
        tracks_XYZ=np.repeat(X[None], T, 0),
        visibility=np.ones((T, n), bool),
        queries_xyt=np.concatenate([xy, np.zeros((n, 1))], -1),
        fx_fy_cx_cy=np.array([fx, fx, 20.0, 16.0]),
    )
    with pytest.raises(InputError, match="allow_pickle"):
        eval_tracking("init", "tapvid3d", tmp_path / "clip.npz")
    raw = np.load(tmp_path / "clip.npz", allow_pickle=True)
    arrays = {k: raw[k] for k in raw.files}
    arrays["images_jpeg_bytes"] = np.array(jpegs)  # fixed-width bytes: no pickle needed
    np.savez(tmp_path / "clip.npz", **arrays)
    rep = eval_tracking("init", "tapvid3d", tmp_path)
    assert rep["metrics"]["tapvid3d"]["average_jaccard"] == pytest.approx(1.0)
    assert "tapvid3d_unscaled" not in rep["metrics"]  # no depth given: only the scale-free metric


def test_novel_view_synth_protocol(tmp_path):
    rep = eval_novel_view("synth", num_videos=1, frames=4, size=SIZE)
    assert len(rep["runs"]) == 8 and rep["protocol"]["directions"][0] == "left"
    assert rep["summary"]["last_frame"]["lpips"] == "unavailable" or isinstance(
        rep["summary"]["last_frame"]["lpips"], float
    )
    assert rep["lpips"] == "available" or rep["lpips"].startswith("unavailable: ")
    curves = rep["curves"]
    assert len(curves["psnr"]) == 4 and curves["coverage"][0] > 0.99  # frame 0: the source camera
    assert min(curves["coverage"]) < curves["coverage"][0]  # the arcball leaves the source view
    # frame 0 and the last frame are at the identity: the true novel view is the original frame there
    for run in rep["runs"]:
        assert run["per_frame"][-1]["psnr"] == pytest.approx(run["last_frame"]["psnr"])
    # 0 degrees: every direction is the source camera, all directions agree
    rep0 = eval_novel_view("synth", num_videos=1, frames=3, size=SIZE, degrees=0.0)
    psnrs = [r["mean_over_frames"]["psnr"] for r in rep0["runs"]]
    assert max(psnrs) - min(psnrs) < 1e-9 and min(rep0["curves"]["coverage"]) > 0.99
    png = write_report(rep, tmp_path / "nv.json")
    assert (
        png.exists() and json.loads((tmp_path / "nv.json").read_text())["summary"]["last_frame"]["psnr"] > 10
    )
    assert "up-left" in _table_text(novel_view_table(rep))


def test_novel_view_rgbd():
    if not (DATA / "rgbd-7scenes").is_dir():
        pytest.skip(f"real RGB-D data not found at {DATA / 'rgbd-7scenes'}")
    rep = eval_novel_view("rgbd", rgbd_frames=9, rgbd_stride=4)
    c = rep["curves"]
    assert c["frame"] == [0, 4, 8]
    assert c["coverage"][0] > 0.8 and c["psnr_covered"][0] > c["psnr_covered"][2] - 1.0
    assert c["psnr_covered"][0] > 20  # frame 0 rendered into its own camera
    assert "last frame" in _table_text(novel_view_table(rep))


def test_cli_eval(tmp_path, monkeypatch):
    monkeypatch.setenv("GSDIT_WEIGHTS", str(tmp_path / "no-weights"))  # d3dpt without weights
    app = typer.Typer()
    app.add_typer(eval_app, name="eval")
    app.callback()(lambda: None)
    runner = CliRunner()
    out = tmp_path / "x.json"
    res = runner.invoke(
        app,
        [
            "eval",
            "tracking",
            "--method",
            "init",
            "--data",
            "synth",
            "--videos",
            "1",
            "--frames",
            "4",
            "--size",
            "32",
            "--queries",
            "50",
            "--json",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "synth-0" in res.output and out.exists() and out.with_suffix(".png").exists()
    assert json.loads(out.read_text())["metrics"]["tapvid"]["average_jaccard"] is not None
    res = runner.invoke(
        app,
        [
            "eval",
            "tracking",
            "--method",
            "d3dpt",
            "--data",
            "synth",
            "--videos",
            "1",
            "--frames",
            "4",
            "--size",
            "32",
        ],
    )
    assert isinstance(res.exception, InputError) and "needs trained weights" in str(res.exception)
    res = runner.invoke(app, ["eval", "tracking", "--method", "init", "--data", "synth", "some/path"])
    assert isinstance(res.exception, InputError) and "takes no PATH" in str(res.exception)
