"""RealEstate10K / CameraCtrl pose .txt: a file written as CameraCtrl documents it reads back as the known
path; gsdit's writer round-trips; CameraCtrl's aspect rule; malformed files give one line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gsdit.camera import look_at, rotation_about_axis
from gsdit.camera.formats import (
    ExportContext,
    ImportContext,
    detect_format,
    formats,
    read_cameras,
    write_cameras,
)
from gsdit.camera.formats.realestate10k import ORIGINAL_SIZE
from gsdit.camera.trajectory import Trajectory
from gsdit.errors import InputError

W, H, T = 640, 360, 24
P = np.array([0.3, -0.2, 4.0])  # the point every camera keeps at its principal point


def known_path() -> tuple[np.ndarray, np.ndarray]:  # [T,4,4] OpenCV c2w, [T,3,3] K
    """An arc around P with a roll about the optical axis and a zoom: P projects to (cx, cy) always."""
    c2w, K = [], []
    for t in range(T):
        a = t / (T - 1)
        eye = P + np.array([2.5 * math.sin(1.2 * a - 0.6), -0.4 - 0.6 * a, -3.5 + a])
        M = look_at(eye, P)
        M[:3, :3] = M[:3, :3] @ rotation_about_axis([0, 0, 1], 0.3 * a)
        f = 400.0 + 300.0 * a
        c2w.append(M)
        K.append([[f, 0, W / 2 + 7], [0, 1.02 * f, H / 2 - 5], [0, 0, 1]])
    return np.array(c2w), np.array(K)


def project(c2w: np.ndarray, K: np.ndarray, X: np.ndarray) -> np.ndarray:  # [T,2]
    Xc = np.einsum("tji,tj->ti", c2w[:, :3, :3], X[None] - c2w[:, :3, 3])
    uv = np.einsum("tij,tj->ti", K, Xc)
    return uv[:, :2] / uv[:, 2:]


def write_cameractrl(path, c2w, K, url="https://www.youtube.com/watch?v=QShWPZxTDoE") -> None:
    """As the RealEstate10K files of CameraCtrl's assets: µs timestamp, fx fy cx cy / (W, H), 0 0, 3x4 w2c."""
    lines = [url]
    for t in range(len(c2w)):
        w2c = np.linalg.inv(c2w[t])
        k = [K[t, 0, 0] / W, K[t, 1, 1] / H, K[t, 0, 2] / W, K[t, 1, 2] / H]
        nums = [f"{x:.9f}" for x in [*k, 0.0, 0.0, *w2c[:3].reshape(-1)]]
        lines.append(" ".join([str(158692025 + 266933 * t), *nums]))
    path.write_text("\n".join(lines) + "\n")


def test_reads_cameractrl_layout(tmp_path):
    c2w, K = known_path()
    f = tmp_path / "0bf152ef84195293.txt"
    write_cameractrl(f, c2w, K)
    assert detect_format(f).name == "realestate10k"
    (traj,) = read_cameras(f, ctx=ImportContext(width=W, height=H))
    assert traj.mode == "global" and traj.time is None and traj.name == f.stem
    np.testing.assert_allclose(traj.c2w, c2w, atol=1e-6)
    np.testing.assert_allclose(traj.K, K, atol=1e-6)
    uv = project(traj.c2w, traj.K, P)
    np.testing.assert_allclose(uv, np.tile([W / 2 + 7, H / 2 - 5], (T, 1)), atol=1e-5)


def test_default_size_is_cameractrls_original_size(tmp_path):
    c2w, K = known_path()
    f = tmp_path / "a.txt"
    write_cameractrl(f, c2w, K)
    (traj,) = read_cameras(f)
    W0, H0 = ORIGINAL_SIZE
    np.testing.assert_allclose(traj.K[:, 0, 0], K[:, 0, 0] / W * W0, rtol=1e-8)
    np.testing.assert_allclose(traj.K[:, 1, 2], K[:, 1, 2] / H * H0, rtol=1e-8)


@pytest.mark.parametrize("size", [(512, 512), (1024, 400)])
def test_other_aspect_follows_cameractrl(tmp_path, size):
    """CameraCtrl inference.py: rescale fx (pose wider than the sample) or fy (narrower)."""
    c2w, K = known_path()
    f = tmp_path / "a.txt"
    write_cameractrl(f, c2w, K)
    w, h = size
    (traj,) = read_cameras(f, ctx=ImportContext(width=w, height=h))
    fx, fy = K[:, 0, 0] / W, K[:, 1, 1] / H
    pose_ratio = 1280 / 720
    if pose_ratio > w / h:
        fx = h * pose_ratio * fx / w
    else:
        fy = (w / pose_ratio) * fy / h
    np.testing.assert_allclose(traj.K[:, 0, 0], fx * w, rtol=1e-8)
    np.testing.assert_allclose(traj.K[:, 1, 1], fy * h, rtol=1e-8)
    np.testing.assert_allclose(traj.K[:, 0, 2], K[:, 0, 2] / W * w, rtol=1e-8)


@pytest.mark.parametrize("mode", ["global", "relative"])
def test_round_trip(tmp_path, mode):
    c2w, K = known_path()
    traj = Trajectory(c2w, K, None, mode, "arc left 30° & back")
    f = write_cameras(traj, tmp_path / "arc.txt", "realestate10k", ExportContext(W, H))
    assert " " not in f.read_text().splitlines()[0]  # line 1 stays one URL token
    for ctx in (ImportContext(width=W, height=H), ImportContext()):  # the size is in line 1
        (back,) = read_cameras(f, ctx=ctx)
        np.testing.assert_allclose(back.c2w, c2w, atol=1e-12)
        np.testing.assert_allclose(back.K, K, atol=1e-9)
        assert back.time is None and back.mode == mode and back.name == "arc left 30° & back"


def test_round_trip_retimed_to_a_microsecond(tmp_path):
    c2w, K = known_path()
    time = np.r_[np.linspace(0, 5, 12), np.full(T - 12, 5.0)]  # slow motion, then freeze
    traj = Trajectory(c2w, K, time, "relative", "slow")
    f = write_cameras(traj, tmp_path / "slow.txt", "realestate10k", ExportContext(W, H, fps=30.0))
    (back,) = read_cameras(f)
    np.testing.assert_allclose(back.time, time, atol=30.0 / 2e6)


def test_writer_needs_K_and_no_skew(tmp_path):
    c2w, K = known_path()
    with pytest.raises(InputError, match="source K"):
        write_cameras(Trajectory(c2w), tmp_path / "a.txt", "realestate10k", ExportContext(W, H))
    K[3, 0, 1] = 2.0
    with pytest.raises(InputError, match="skew"):
        write_cameras(Trajectory(c2w, K), tmp_path / "a.txt", "realestate10k", ExportContext(W, H))
    assert not (tmp_path / "a.txt").exists()
    c2w, K = known_path()
    write_cameras(Trajectory(c2w), tmp_path / "b.txt", "realestate10k", ExportContext(W, H, K=K[0]))
    np.testing.assert_allclose(read_cameras(tmp_path / "b.txt")[0].K, np.repeat(K[:1], T, 0), atol=1e-9)


def test_not_detected_for_traj_txt(tmp_path):
    f = tmp_path / "traj.txt"
    f.write_text("0 -5 -10\n0 10 30\n0 0.2 0.5\n")
    assert not formats()["realestate10k"].detect(f, f.read_text())


def _lines(tmp_path, edit) -> object:
    c2w, K = known_path()
    f = tmp_path / "bad.txt"
    write_cameractrl(f, c2w, K)
    lines = f.read_text().splitlines()
    edit(lines)
    f.write_text("\n".join(lines) + "\n")
    return f


def _set(i, j, value):
    def edit(lines):
        parts = lines[i].split()
        parts[j] = value
        lines[i] = " ".join(parts)

    return edit


def _nonrigid(lines):
    parts = lines[3].split()
    parts[7] = str(float(parts[7]) * 1.5)
    lines[3] = " ".join(parts)


MALFORMED = {
    "too_few_numbers": (lambda ls: ls.__setitem__(2, " ".join(ls[2].split()[:18])), r"line 3: expected 19"),
    "nan": (_set(1, 9, "nan"), r"line 2: non-finite"),
    "word": (_set(5, 12, "x0.5"), r"line 6: 'x0.5' is not a number"),
    "non_rigid": (_nonrigid, r"line 4: the world-to-camera matrix is not a rigid"),
    "zero_focal": (_set(7, 1, "0"), r"line 8: focal lengths"),
    "no_cameras": (lambda ls: ls.__delitem__(slice(1, None)), r"no camera lines"),
    "bad_gsdit_mode": (
        lambda ls: ls.__setitem__(0, "https://gsdit.invalid/trajectory?mode=sideways"),
        r"line 1: mode must be",
    ),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_one_line(tmp_path, case):
    edit, match = MALFORMED[case]
    f = _lines(tmp_path, edit)
    with pytest.raises(InputError, match=match) as e:
        read_cameras(f, "realestate10k", ImportContext(width=W, height=H))
    assert str(f) in str(e.value) and "\n" not in str(e.value)
