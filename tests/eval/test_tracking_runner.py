"""The tracking benchmark: an oracle scores perfectly through the whole protocol, the baselines rank as
they must, the file readers' paths work, and the CLI writes the report."""

from __future__ import annotations

import io
import json
import pickle

import numpy as np
import pytest
import typer
from paths import DATA
from PIL import Image
from typer.testing import CliRunner

from gsdit.cli.eval import eval_app
from gsdit.errors import InputError
from gsdit.eval.report import TrackingReport, VideoScores
from gsdit.eval.rgbd_gt import rgbd_tracks
from gsdit.eval.tracking_runner import eval_tracking, evaluate_video
from gsdit.eval.videos import rgbd_videos, synth_videos
from gsdit.io.rgbd import load_rgbd_folder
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


def test_oracle_is_perfect_and_dis_beats_init_on_synth(monkeypatch):
    video = next(synth_videos((0,), frames=FRAMES, size=SIZE, num_queries=200))
    scene, _ = sequence_scene(0, FRAMES, SIZE, SIZE)
    gt = dense_tracks(scene, 0)
    monkeypatch.setitem(api._METHODS, "oracle", api._Method(lambda *a, **k: _Oracle(gt), "test oracle"))
    r = evaluate_video(video, "oracle")
    assert isinstance(r, VideoScores) and r.meta == {"seed": 0, "query_frame": 0}
    for g in ("tapvid", "tapvid3d", "tapvid3d_unscaled"):
        assert OFFICIAL <= set(r.metrics[g])
        assert r.metrics[g]["average_jaccard"] == pytest.approx(1.0)
        assert r.metrics[g]["occlusion_accuracy"] == pytest.approx(1.0)
    dis, init = evaluate_video(video, "dis"), evaluate_video(video, "init")
    assert dis.metrics["tapvid"]["average_jaccard"] > init.metrics["tapvid"]["average_jaccard"]
    assert init.metrics["tapvid"]["average_jaccard"] < 0.95


def test_rgbd_runner_with_an_oracle(monkeypatch):
    if not (DATA / "rgbd-7scenes").is_dir():
        pytest.skip(f"real RGB-D data not found at {DATA / 'rgbd-7scenes'}")
    video = next(rgbd_videos(clip_frames=4, num_clips=1, num_queries=300))
    clip = load_rgbd_folder(DATA / "rgbd-7scenes", max_frames=4)
    gt = rgbd_tracks(clip.depth, clip.K, clip.c2w, 0).tracks
    monkeypatch.setitem(api._METHODS, "oracle", api._Method(lambda *a, **k: _Oracle(gt), "test oracle"))
    r = evaluate_video(video, "oracle")
    assert r.metrics["tapvid"]["average_jaccard"] == pytest.approx(1.0)
    assert r.metrics["tapvid3d"]["average_jaccard"] == pytest.approx(1.0)
    assert video.frames.shape == (4, 480, 640, 3) and np.all(
        video.depth[0][video.query_xy[:, 1].astype(int), video.query_xy[:, 0].astype(int)] > 0
    )


def test_tracking_report_means_and_argument_checks():
    rep = eval_tracking("init", "synth", num_videos=2, num_queries=64, frames=FRAMES, size=SIZE)
    assert isinstance(rep, TrackingReport) and [v.name for v in rep.videos] == ["synth-0", "synth-1"]
    assert OFFICIAL <= set(rep.metrics["tapvid"]) and OFFICIAL <= set(rep.metrics["tapvid3d"])
    mean = np.mean([v.metrics["tapvid"]["average_jaccard"] for v in rep.videos])
    assert rep.metrics["tapvid"]["average_jaccard"] == pytest.approx(mean)
    assert rep.protocol["seeds"] == [0, 1] and rep.protocol["frames"] == FRAMES
    with pytest.raises(InputError, match="unknown --method"):
        eval_tracking("nope", "synth")
    with pytest.raises(InputError, match="--data must be one of"):
        eval_tracking("init", "kinetics")
    with pytest.raises(InputError, match="needs PATH"):
        eval_tracking("init", "tapvid")
    with pytest.raises(InputError, match="--scaling"):
        eval_tracking("init", "synth", scaling="local_neighborhood")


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
    assert rep.metrics["tapvid"]["average_jaccard"] == pytest.approx(1.0)
    assert "tapvid3d" not in rep.metrics

    fx = 30.0
    xy = rng.uniform(5, 35, (n, 2))
    z = 2.0  # a fronto-parallel plane: constant-depth 3D points are right up to the global (median) scale
    X = np.stack([(xy[:, 0] - 20) / fx * z, (xy[:, 1] - 16) / fx * z, np.full(n, z)], -1)
    jpegs = []
    for frame in video:
        b = io.BytesIO()
        Image.fromarray(frame).save(b, format="JPEG")
        jpegs.append(b.getvalue())
    arrays = dict(
        tracks_XYZ=np.repeat(X[None], T, 0),
        visibility=np.ones((T, n), bool),
        queries_xyt=np.concatenate([xy, np.zeros((n, 1))], -1),
        fx_fy_cx_cy=np.array([fx, fx, 20.0, 16.0]),
    )
    np.savez(tmp_path / "clip.npz", images_jpeg_bytes=np.array(jpegs, dtype=object), **arrays)
    with pytest.raises(InputError, match="allow_pickle"):
        eval_tracking("init", "tapvid3d", tmp_path / "clip.npz")
    np.savez(tmp_path / "clip.npz", images_jpeg_bytes=np.array(jpegs), **arrays)  # fixed-width bytes
    rep = eval_tracking("init", "tapvid3d", tmp_path)
    assert rep.metrics["tapvid3d"]["average_jaccard"] == pytest.approx(1.0)
    assert "tapvid3d_unscaled" not in rep.metrics  # no depth given: only the scale-free metric


def test_cli_eval(tmp_path, monkeypatch):
    monkeypatch.setenv("GSDIT_WEIGHTS", str(tmp_path / "no-weights"))  # d3dpt without weights
    app = typer.Typer()
    app.add_typer(eval_app, name="eval")
    app.callback()(lambda: None)
    runner = CliRunner()
    out = tmp_path / "x.json"
    small = ["--data", "synth", "--videos", "1", "--frames", "4", "--size", "32"]
    args = ["eval", "tracking", "--method", "init", *small, "--queries", "50", "--json", out]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "synth-0" in res.output and out.exists() and out.with_suffix(".png").exists()
    doc = json.loads(out.read_text())
    assert doc["metrics"]["tapvid"]["average_jaccard"] is not None and doc["plot"] == "x.png"
    assert doc["videos"][0]["num_queries"] == 50
    res = runner.invoke(app, ["eval", "tracking", "--method", "d3dpt", *small])
    assert isinstance(res.exception, InputError) and "needs trained weights" in str(res.exception)
    res = runner.invoke(app, ["eval", "tracking", "--method", "init", "--data", "synth", "some/path"])
    assert isinstance(res.exception, InputError) and "takes no PATH" in str(res.exception)
