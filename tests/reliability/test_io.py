"""Reliability of input/output: frame-indexed folders, damaged videos, interrupted and failing writes, and
damaged depth files.

Categories: ``silent`` (a wrong result without a word), ``leftovers`` (files an interrupted run leaves
behind), ``disk`` (a full or read-only disk), ``depthfile`` (broken depth files), ``layering`` (io is the
floor below camera). Each docstring says whether the case was a defect before or already answered cleanly.
The "clean before" refusals through ``gsdit render`` named the problem in one error line, but after an INFO
line about the loaded clip, which load_clip now logs at debug level (shown with ``gsdit -v``).
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import av
import cv2
import numpy as np
import pytest
from harness import assert_refused

import gsdit
from gsdit.depth import load_depth, save_depth
from gsdit.errors import InputError
from gsdit.io import atomic
from gsdit.io.atomic import atomic_dir, atomic_path
from gsdit.io.frames import masks_for_clip, write_frames
from gsdit.io.outputs import check_output_file, check_writable_dir
from gsdit.io.video import load_clip, write_video

REPO = Path(gsdit.__file__).resolve().parent.parent
T, H, W = 6, 32, 48


def frames_(n: int = T) -> np.ndarray:
    """Frames whose grey level tells the frame: 20·t (+ a gradient so that the codec has detail)."""
    ramp = np.linspace(0, 60, W, dtype=np.float32)[None, :, None]
    return np.stack([np.clip(20 * t + ramp + np.zeros((H, W, 3)), 0, 255) for t in range(n)]).astype(np.uint8)


def depth_pngs(folder: Path, numbers, name="{:05d}.png") -> None:
    """16-bit PNGs whose value (mm) tells the frame number: 1000·(k+1)."""
    folder.mkdir(parents=True, exist_ok=True)
    for k in numbers:
        assert cv2.imwrite(str(folder / name.format(k)), np.full((H, W), 1000 * (k + 1), np.uint16))


def render_with_depth(tmp_path, clip_folder, depth):
    return ["render", clip_folder, "--depth", depth, "-t", "static", "--out", tmp_path / "o"]


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# ---------------------------------------------------------------------------------------------------------
# silent: frame-indexed folders are matched by number


def test_silent_depth_folder_gap_is_refused(tmp_path, capsys):
    """16-bit PNG depth folder with one file missing shifted every later frame by one (defect before)."""
    write_frames(tmp_path / "frames", frames_())
    depth_pngs(tmp_path / "depth", [0, 1, 3, 4, 5])  # 00002.png is missing
    assert_refused(
        render_with_depth(tmp_path, tmp_path / "frames", tmp_path / "depth"),
        tmp_path,
        capsys,
        "depth folder",
        "no file for frame 2",
    )


def test_silent_depth_folder_gap_for_a_video_is_refused(tmp_path):
    """A video's depth folder with a gap, clip = its first frames: later frames shifted (defect before)."""
    write_video(tmp_path / "v.mp4", frames_(), 24)
    depth_pngs(tmp_path / "depth", [0, 2, 3, 4, 5])
    clip = load_clip(tmp_path / "v.mp4", max_frames=4)
    with pytest.raises(InputError, match="no file for frame 1"):
        load_depth(tmp_path / "depth", clip)


def test_silent_depth_folder_counted_from_one_is_refused(tmp_path):
    """1-based depth files for a 0-based video with a frame selection were off by one (defect before)."""
    write_video(tmp_path / "v.mp4", frames_(), 24)
    depth_pngs(tmp_path / "depth", range(1, T + 1))
    clip = load_clip(tmp_path / "v.mp4", start=1, stride=2)
    with pytest.raises(InputError, match="numbered from 1, the clip's source frames from 0"):
        load_depth(tmp_path / "depth", clip)


def test_silent_depth_folder_is_matched_by_number(tmp_path):
    """Depth folders pair with frames by number: whole-video folders, 1-based frame folders, the clip's own
    folder (the rule of gsdit.io.frames; clean before where the folder had no gap)."""
    write_frames(tmp_path / "frames", frames_())
    depth_pngs(tmp_path / "depth", range(T))
    clip = load_clip(tmp_path / "frames", start=1, stride=2)
    np.testing.assert_allclose(load_depth(tmp_path / "depth", clip)[:, 0, 0], [2.0, 4.0, 6.0])
    # frames and depth numbered from 1 (ffmpeg's %04d), a selection of them
    write_frames(tmp_path / "f1", frames_(), start_number=1)
    depth_pngs(tmp_path / "d1", range(1, T + 1), name="depth-{:04d}.png")
    clip1 = load_clip(tmp_path / "f1", start=2, max_frames=2)
    assert clip1.meta["frame_numbers"] == [3, 4] and clip1.meta["first_frame_number"] == 1
    np.testing.assert_allclose(load_depth(tmp_path / "d1", clip1)[:, 0, 0], [4.0, 5.0])
    # the clip's own depth (as `gsdit depth` writes it: 00000.png, ... one per clip frame)
    save_depth(tmp_path / "own", np.stack([np.full((H, W), 7.0 + t, np.float32) for t in range(3)]))
    np.testing.assert_allclose(load_depth(tmp_path / "own", clip)[:, 0, 0], [7.0, 8.0, 9.0])


def test_silent_mask_folder_gap_is_refused(tmp_path):
    """A mask folder with one file missing shifted every later mask by one (defect before)."""
    write_frames(tmp_path / "frames", frames_())
    write_frames(tmp_path / "masks", np.zeros((T, H, W), bool))
    (tmp_path / "masks" / "00003.png").unlink()
    with pytest.raises(InputError, match=r"mask folder .*masks has no file for frame 3"):
        load_clip(tmp_path / "frames", masks=tmp_path / "masks")
    clip = load_clip(tmp_path / "frames", max_frames=5)
    with pytest.raises(InputError, match="no file for frame 3"):
        masks_for_clip(tmp_path / "masks", clip)
    assert masks_for_clip(tmp_path / "masks", load_clip(tmp_path / "frames", max_frames=3)).shape == (3, H, W)


# ---------------------------------------------------------------------------------------------------------
# silent: damaged videos


def faststart(src: Path, dst: Path) -> None:
    """Remux ``src`` with the moov atom first (as phones and web encoders write mp4)."""
    with av.open(str(src)) as i, av.open(str(dst), "w", options={"movflags": "faststart"}) as o:
        s = o.add_stream_from_template(i.streams.video[0])
        for p in i.demux(i.streams.video[0]):
            if p.dts is not None:
                p.stream = s
                o.mux(p)


def test_silent_truncated_faststart_mp4_is_refused(tmp_path, capsys):
    """A faststart mp4 cut in half was accepted as a shorter clip (defect before)."""
    rng = np.random.default_rng(0)
    noisy = (rng.random((12, H, W, 3)) * 255).astype(np.uint8)  # every frame costs about the same bytes
    write_video(tmp_path / "plain.mp4", noisy, 24)
    faststart(tmp_path / "plain.mp4", tmp_path / "full.mp4")
    data = (tmp_path / "full.mp4").read_bytes()
    assert data.find(b"moov") < data.find(b"mdat")  # really faststart
    (tmp_path / "half.mp4").write_bytes(data[: len(data) // 2])
    assert load_clip(tmp_path / "full.mp4").num_frames == 12
    np.save(tmp_path / "d.npy", np.ones((12, H, W), np.float32))
    line = assert_refused(
        render_with_depth(tmp_path, tmp_path / "half.mp4", tmp_path / "d.npy"),
        tmp_path,
        capsys,
        "half.mp4",
    )
    assert "cut short or damaged" in line or "cannot decode" in line
    assert load_clip(tmp_path / "half.mp4", max_frames=2).num_frames == 2  # the intact start is still usable


def test_silent_truncated_plain_mp4_is_refused(tmp_path):
    """An mp4 with its index at the end, cut in half, cannot be opened (clean before)."""
    write_video(tmp_path / "v.mp4", frames_(), 24)
    data = (tmp_path / "v.mp4").read_bytes()
    (tmp_path / "cut.mp4").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="cut.mp4"):
        load_clip(tmp_path / "cut.mp4")


# ---------------------------------------------------------------------------------------------------------
# leftovers: interrupted writes

WRITER = """
import sys, time
from gsdit.io.atomic import atomic_dir, atomic_path
from gsdit.utils.signals import install
install()
target, kind = sys.argv[1], sys.argv[2]
with (atomic_dir if kind == "dir" else atomic_path)(target) as tmp:
    (tmp / "x.bin" if kind == "dir" else tmp).write_bytes(b"half")
    print("ready", flush=True)
    time.sleep(60)
"""


def _default_signals() -> None:  # in the child: a run started from a shell, whatever ran the tests
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


def start_writer(target: Path, kind: str = "file", default_signals: bool = True) -> subprocess.Popen:
    """A writer in the middle of an atomic write. ``default_signals``: SIGTERM and SIGHUP as a shell gives
    them, even when the tests run under ``nohup`` (which makes SIGHUP ignored in every child); else the
    dispositions this process has."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    p = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(target), kind],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        env=env,
        text=True,
        preexec_fn=_default_signals if default_signals else None,
    )
    assert p.stdout.readline().strip() == "ready"
    return p


def partials(folder: Path) -> list[str]:
    return [n for n in listing(folder) if ".partial" in n or n.endswith(".old")]


def test_leftovers_sigterm_removes_the_partial(tmp_path):
    """SIGTERM (and SIGHUP) killed a write without cleanup, leaving a .partial (defect before)."""
    for sig, kind in ((signal.SIGTERM, "file"), (signal.SIGHUP, "dir")):
        target = tmp_path / ("out.npz" if kind == "file" else "frames")
        p = start_writer(target, kind)
        assert len(partials(tmp_path)) == 1
        p.send_signal(sig)
        p.wait(timeout=30)
        assert partials(tmp_path) == [] and not target.exists()


def test_leftovers_sighup_ignored_under_nohup_stays_ignored(tmp_path):
    """A run started under ``nohup`` (SIGHUP ignored) must survive a hang-up: gsdit's handlers leave an
    ignored signal alone, so the write goes on (clean before). The suite's SIGHUP case failed when the suite
    itself ran under nohup, because its writer inherited the ignored SIGHUP: the writers now get a shell's
    signals unless a case asks otherwise."""
    target = tmp_path / "out.npz"
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        p = start_writer(target, default_signals=False)  # inherits the ignored SIGHUP, as under nohup
    finally:
        signal.signal(signal.SIGHUP, previous)
    try:
        p.send_signal(signal.SIGHUP)
        with pytest.raises(subprocess.TimeoutExpired):
            p.wait(timeout=1.5)  # still writing
        assert len(partials(tmp_path)) == 1
    finally:
        p.kill()
        p.wait(timeout=30)


def test_leftovers_sigkill_partial_is_swept_by_the_next_write(tmp_path):
    """SIGKILL's .partial stayed forever; the next write to the same target now removes it (defect before)."""
    for kind in ("file", "dir"):
        target = tmp_path / ("out.npz" if kind == "file" else "frames")
        p = start_writer(target, kind)
        p.kill()
        p.wait(timeout=30)
        assert len(partials(tmp_path)) == 1  # SIGKILL cannot be caught
        other = tmp_path / ("other.npz" if kind == "file" else "others")
        with (atomic_path if kind == "file" else atomic_dir)(other) as tmp:
            (tmp / "y" if kind == "dir" else tmp).write_bytes(b"other")
        assert len(partials(tmp_path)) == 1  # a write to another target leaves it alone
        with (atomic_path if kind == "file" else atomic_dir)(target) as tmp:
            (tmp / "y" if kind == "dir" else tmp).write_bytes(b"whole")
        assert partials(tmp_path) == []
        assert target.exists()


def test_leftovers_partial_of_a_live_writer_is_kept(tmp_path):
    """A second write must not remove the .partial of a writer still running (new rule, clean before)."""
    target = tmp_path / "out.npz"
    p = start_writer(target)
    try:
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"mine")
        assert len(partials(tmp_path)) == 1 and target.read_bytes() == b"mine"
    finally:
        p.kill()
        p.wait(timeout=30)
    (tmp_path / ".out.junk.partial.npz").write_bytes(b"not ours by name")  # not gsdit's pattern: kept
    with atomic_path(target) as tmp:
        tmp.write_bytes(b"again")
    assert partials(tmp_path) == [".out.junk.partial.npz"]


def test_leftovers_old_folder_of_a_cut_swap(tmp_path):
    """A kill between atomic_dir's two renames left .NAME.old (and NAME missing) for good (defect before)."""
    out = tmp_path / "frames"
    (tmp_path / ".frames.old").mkdir()
    (tmp_path / ".frames.old" / "a.png").write_bytes(b"previous")
    with pytest.raises(RuntimeError), atomic_dir(out):
        raise RuntimeError("the next run fails")
    assert listing(tmp_path) == ["frames"] and (out / "a.png").read_bytes() == b"previous"  # put back
    (tmp_path / ".frames.old").mkdir()  # the swap had finished: the old copy is garbage
    with atomic_dir(out) as tmp:
        (tmp / "b.png").write_bytes(b"new")
    assert listing(tmp_path) == ["frames"] and listing(out) == ["b.png"]


def test_leftovers_interrupted_swap_keeps_the_previous_folder(tmp_path, monkeypatch):
    """Ctrl-C/SIGTERM between atomic_dir's two renames left NAME missing (defect before)."""
    out = tmp_path / "frames"
    out.mkdir()
    (out / "a.png").write_bytes(b"previous")
    real, calls = os.replace, []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 2:  # NAME -> .NAME.old done, .partial -> NAME not yet
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(KeyboardInterrupt), atomic_dir(out) as tmp:
        (tmp / "b.png").write_bytes(b"new")
    assert listing(tmp_path) == ["frames"] and listing(out) == ["a.png"]


def test_leftovers_terminated_is_a_keyboard_interrupt():
    """SIGTERM inside terminate_gracefully raises Terminated, a KeyboardInterrupt (defect before)."""
    from gsdit.utils.signals import Terminated, terminate_gracefully

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt) as e, terminate_gracefully():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    assert isinstance(e.value, Terminated) and e.value.exit_code == 128 + signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is before


# ---------------------------------------------------------------------------------------------------------
# disk: full or read-only


def enospc(*_a, **_k):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_disk_full_atomic_file(tmp_path, monkeypatch):
    """np.save on a full disk gave a traceback (defect before): one line naming the output, nothing left."""
    monkeypatch.setattr(np, "save", enospc)
    out = tmp_path / "d.npy"
    with pytest.raises(InputError, match=rf"cannot write {out}: No space left on device"):
        save_depth(out, np.ones((2, 4, 4), np.float32))
    assert listing(tmp_path) == []


def test_disk_full_atomic_dir(tmp_path, monkeypatch):
    """A PNG folder on a full disk gave a traceback (defect before): one line, nothing left."""
    real = cv2.imwrite
    calls = []

    def imwrite(path, img, *a):
        calls.append(path)
        return real(path, img, *a) if len(calls) < 2 else enospc()

    monkeypatch.setattr(cv2, "imwrite", imwrite)
    with pytest.raises(InputError, match=r"cannot write .*frames: No space left on device"):
        write_frames(tmp_path / "frames", frames_())
    assert listing(tmp_path) == []


def test_disk_png_writer_failure(tmp_path, monkeypatch):
    """cv2.imwrite returning False gave an OSError traceback (defect before): one line naming the output."""
    monkeypatch.setattr(cv2, "imwrite", lambda *a: False)
    with pytest.raises(InputError, match=r"cannot write .*depth: the PNG writer failed on 00000.png"):
        save_depth(tmp_path / "depth", np.ones((2, 4, 4), np.float32))
    with pytest.raises(InputError, match=r"cannot write .*frames"):
        write_frames(tmp_path / "frames", frames_(2))
    assert listing(tmp_path) == []


def test_disk_full_video_writer(tmp_path, monkeypatch):
    """The video writer on a full disk gave a traceback (defect before): one line naming the mp4."""
    real_open = av.open

    class FullDisk:
        def __init__(self, container):
            self.c = container

        def __enter__(self):
            self.c.__enter__()
            return self

        def __exit__(self, *exc):
            return self.c.__exit__(*exc)

        def add_stream(self, *a, **k):
            return self.c.add_stream(*a, **k)

        def mux(self, packet):
            enospc()

    monkeypatch.setattr(av, "open", lambda *a, **k: FullDisk(real_open(*a, **k)))
    out = tmp_path / "x.mp4"
    with pytest.raises(InputError, match=rf"cannot write {out}: No space left on device"):
        write_video(out, frames_(), 24)
    assert listing(tmp_path) == []


def test_disk_read_only_target(tmp_path, monkeypatch):
    """A folder that refuses new files gave a traceback (defect before): one line naming the output."""

    def mkstemp(*_a, **_k):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

    monkeypatch.setattr(atomic.tempfile, "mkstemp", mkstemp)
    with pytest.raises(InputError, match=r"cannot write .*d.npz: Permission denied"):
        save_depth(tmp_path / "d.npz", np.ones((2, 4, 4), np.float32))
    assert listing(tmp_path) == []


def test_disk_parent_is_a_file(tmp_path):
    """An output below a regular file gave a FileExistsError traceback (defect before)."""
    (tmp_path / "file").write_bytes(b"user data")
    with pytest.raises(InputError, match=r"cannot write .*file/sub/d.npy: a parent of it is a file"):
        save_depth(tmp_path / "file" / "sub" / "d.npy", np.ones((1, 4, 4), np.float32))
    assert listing(tmp_path) == ["file"] and (tmp_path / "file").read_bytes() == b"user data"


def test_disk_output_checks_before_work(tmp_path, monkeypatch):
    """check_output_file / check_writable_dir refuse unwritable outputs up front and create nothing (new)."""
    (tmp_path / "file").write_bytes(b"x")
    (tmp_path / "dir").mkdir()
    ok = tmp_path / "new" / "deeper" / "t.npz"
    assert check_output_file(ok, "--out", ".npz") == ok
    assert check_writable_dir(tmp_path / "new" / "out", "--out") == tmp_path / "new" / "out"
    with pytest.raises(InputError, match="--out .*t.txt must end in .npz"):
        check_output_file(tmp_path / "t.txt", "--out", ".npz")
    with pytest.raises(InputError, match="--vis .* is a folder"):
        check_output_file(tmp_path / "dir", "--vis")
    with pytest.raises(InputError, match=r"--out .*: cannot create its folder \(.*file is not a folder\)"):
        check_output_file(tmp_path / "file" / "t.npz", "--out", ".npz")
    with pytest.raises(InputError, match="--out .*file is a file, not a folder"):
        check_writable_dir(tmp_path / "file", "--out")
    with pytest.raises(InputError, match="cannot create its folder"):
        check_writable_dir(tmp_path / "file" / "out", "--out")
    monkeypatch.setattr(os, "access", lambda *a: False)  # as a non-root user in a read-only folder
    with pytest.raises(InputError, match="not writable"):
        check_writable_dir(tmp_path / "dir", "--out")
    with pytest.raises(InputError, match="not writable"):
        check_output_file(tmp_path / "dir" / "t.npz", "--out", ".npz")
    assert listing(tmp_path) == ["dir", "file"]


# ---------------------------------------------------------------------------------------------------------
# depthfile: broken depth files


@pytest.fixture
def clip_folder(tmp_path):
    write_frames(tmp_path / "frames", frames_())
    return tmp_path / "frames"


def test_depthfile_nan_only_frame(tmp_path, capsys, clip_folder):
    """A .npy whose frame 2 is all NaN was rendered as a frame without depth (defect before)."""
    d = np.ones((T, H, W), np.float32)
    d[2] = np.nan
    np.save(tmp_path / "d.npy", d)
    argv = render_with_depth(tmp_path, clip_folder, tmp_path / "d.npy")
    assert_refused(argv, tmp_path, capsys, "d.npy", "frame 2")


def test_depthfile_all_zero_png(tmp_path, capsys, clip_folder):
    """A 16-bit PNG of only zeros (no measurement anywhere) was taken silently (defect before)."""
    depth_pngs(tmp_path / "depth", range(T))
    cv2.imwrite(str(tmp_path / "depth" / "00004.png"), np.zeros((H, W), np.uint16))
    assert_refused(render_with_depth(tmp_path, clip_folder, tmp_path / "depth"), tmp_path, capsys, "frame 4")


@pytest.mark.parametrize(
    "name, array, needle",
    [
        ("rgb.npy", np.ones((T, H, W, 3), np.float32), "numeric [T,H,W]"),
        ("bool.npy", np.ones((T, H, W), bool), "bool"),
        ("complex.npy", np.ones((T, H, W), np.complex64), "complex"),
        ("short.npy", np.ones((T - 2, H, W), np.float32), "has shape"),
    ],
)
def test_depthfile_wrong_shape_or_dtype(tmp_path, capsys, clip_folder, name, array, needle):
    """Depth arrays of the wrong shape or dtype (clean before)."""
    np.save(tmp_path / name, array)
    assert_refused(render_with_depth(tmp_path, clip_folder, tmp_path / name), tmp_path, capsys, name, needle)


def test_depthfile_no_unpickling(tmp_path, capsys, clip_folder):
    """An .npz with object arrays and a .npy that is a pickle are refused unread (clean before)."""
    np.savez(tmp_path / "obj.npz", depth=np.array([None, 1], dtype=object))
    (tmp_path / "pickle.npy").write_bytes(b"\x80\x04\x95\x05\x00\x00\x00\x00\x00\x00\x00}\x94.")  # pickled {}
    np.save(tmp_path / "objects.npy", np.array([None, 1], dtype=object), allow_pickle=True)
    for name in ("obj.npz", "pickle.npy", "objects.npy"):
        assert_refused(render_with_depth(tmp_path, clip_folder, tmp_path / name), tmp_path, capsys, name)


def test_depthfile_truncated_or_corrupt_npz(tmp_path, capsys, clip_folder):
    """A truncated .npz (BadZipFile) or a corrupt member (zlib.error) gave a traceback (defect before)."""
    noise = np.random.default_rng(0).random((T, H, W)).astype(np.float32)
    np.savez_compressed(tmp_path / "d.npz", depth=noise)
    data = (tmp_path / "d.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    bad = bytearray(data)
    bad[100:140] = bytes(40)
    (tmp_path / "corrupt.npz").write_bytes(bytes(bad))
    (tmp_path / "cut.npy").write_bytes(b"\x93NUMPY" + bytes(20))
    for name in ("cut.npz", "corrupt.npz", "cut.npy"):
        argv = render_with_depth(tmp_path, clip_folder, tmp_path / name)
        assert_refused(argv, tmp_path, capsys, "cannot read depth", name)


def test_depthfile_png_folder_of_colour_images(tmp_path, capsys, clip_folder):
    """A depth folder of colour PNGs (clean before)."""
    write_frames(tmp_path / "depth", frames_())
    assert_refused(render_with_depth(tmp_path, clip_folder, tmp_path / "depth"), tmp_path, capsys, "channels")


# ---------------------------------------------------------------------------------------------------------
# layering


def test_layering_io_does_not_import_camera(tmp_path):
    """gsdit.io imported gsdit.camera (inside load_clip) while camera imports io (defect before)."""
    code = (
        "import sys, numpy as np; import gsdit.io, gsdit.depth; from gsdit.io import load_clip; "
        "from gsdit.io.frames import write_frames; "
        f"write_frames({str(tmp_path / 'f')!r}, np.zeros((2, 8, 8, 3), np.uint8)); "
        f"load_clip({str(tmp_path / 'f')!r}, fov=50); "
        "bad = [m for m in sys.modules if m.startswith('gsdit.camera')]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env=dict(os.environ, PYTHONPATH=str(REPO)))
