"""The seam metric (gsdit.eval.seams) on synthetic frame sequences whose jumps are known."""

from __future__ import annotations

import numpy as np
import pytest

from gsdit.eval.seams import frame_differences, seam_report


def _ramp(n: int, step: float = 2.0, jumps: dict[int, float] | None = None) -> np.ndarray:
    """Constant frames whose value grows by ``step`` per frame, plus ``jumps[i]`` from frame i + 1 on."""
    values = np.arange(n, dtype=np.float64) * step
    for i, size in (jumps or {}).items():
        values[i + 1 :] += size
    return np.broadcast_to(values[:, None, None, None], (n, 4, 6, 3)).copy()


def test_frame_differences_are_mean_absolute_changes():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (5, 3, 4, 3), dtype=np.uint8)
    d = frame_differences(frames)
    expect = [np.mean(np.abs(frames[i + 1].astype(int) - frames[i].astype(int))) for i in range(4)]
    np.testing.assert_allclose(d, expect)  # no uint8 wrap-around
    assert frame_differences(frames[:1]).shape == (0,)


def test_a_jump_at_the_seam_is_its_size_over_the_step():
    # windows [0, 12) and [9, 20): shared frames 9..11, seam pairs 8..11; a jump of 20 at pair 10
    frames = _ramp(20, jumps={10: 20.0})
    rep = seam_report(frames, [(0, 12), (9, 20)])
    (seam,) = rep["seams"]
    assert seam["frames"] == [9, 11] and seam["pairs"] == [8, 11]
    assert rep["within_median"] == pytest.approx(2.0) and rep["within_pairs"] == 19 - 4
    assert seam["ratio"] == pytest.approx(22.0 / 2.0) and rep["max_ratio"] == pytest.approx(11.0)
    assert seam["mean_ratio"] == pytest.approx((2 + 2 + 22 + 2) / 4 / 2)


def test_a_seamless_video_has_ratio_one_and_a_jump_inside_a_window_is_no_seam():
    frames = _ramp(30, jumps={3: 50.0})  # the jump is inside window 0
    rep = seam_report(frames, [(0, 13), (8, 21), (16, 30)])
    assert [s["pairs"] for s in rep["seams"]] == [[7, 12], [15, 20]]
    assert all(s["ratio"] == pytest.approx(1.0) for s in rep["seams"])
    assert rep["within_median"] == pytest.approx(2.0)


def test_hard_cut_windows_and_windows_past_the_end():
    frames = _ramp(10, step=1.0, jumps={4: 3.0})
    rep = seam_report(frames, [(0, 5), (5, 13)])  # the second window runs over 3 padded frames
    (seam,) = rep["seams"]
    assert seam["frames"] == [5, 4] and seam["pairs"] == [4, 4]  # the one pair across the cut
    assert seam["ratio"] == pytest.approx(4.0)
    assert len(rep["differences"]) == 9


def test_one_window_has_no_seams_and_no_reference_gives_none():
    frames = _ramp(9)
    assert seam_report(frames, [(0, 9)])["seams"] == [] and seam_report(frames, [(0, 9)])["max_ratio"] is None
    rep = seam_report(_ramp(5), [(0, 5), (0, 5)])  # every pair is a seam pair
    assert rep["within_median"] is None and rep["seams"][0]["ratio"] is None
    flat = seam_report(np.zeros((12, 2, 2, 3)), [(0, 8), (4, 12)])  # median 0: no ratio
    assert flat["within_median"] == 0 and flat["max_ratio"] is None


def test_a_four_frame_rhythm_reads_as_a_seam_plainly_but_not_phase_matched():
    """Changes of 6, 4, 2, 1 repeating every 4 frames (as a causal VAE's latent frames give): the plain
    max-over-median ratio is 6/4 (the inside pairs 0..6, 17, 18, 25..30 have median 4), the phase-matched
    one is 1; a real jump still shows."""
    steps = np.tile([6.0, 4.0, 2.0, 1.0], 10)[:39]
    values = np.concatenate([[0.0], np.cumsum(steps)])
    frames = np.broadcast_to(values[:, None, None, None], (40, 2, 2, 3)).copy()
    windows = [(0, 17), (8, 25), (20, 37), (32, 49)]
    rep = seam_report(frames, windows)
    assert rep["phase_medians"] == pytest.approx([6.0, 4.0, 2.0, 1.0])
    assert rep["within_median"] == pytest.approx(4.0) and rep["max_ratio"] == pytest.approx(6.0 / 4.0)
    assert rep["max_phase_ratio"] == pytest.approx(1.0)
    assert rep["within_max_ratio"] == pytest.approx(6.0 / 4.0)  # the rhythm alone, no seam
    frames[25:] += 30.0  # a jump of 30 at pair 24, inside the seam of windows 1 and 2 (pairs 19..24)
    rep = seam_report(frames, windows)
    assert rep["seams"][1]["phase_ratio"] == pytest.approx((6.0 + 30.0) / 6.0)
    assert rep["seams"][0]["phase_ratio"] == pytest.approx(1.0)
