"""The viewer page (viser) and its plain-Python API.

GUI contract (labels the page shows; the browser test finds them by these):

- slider "Time" (source frame t, 0..T-1), checkbox "Play";
- dropdown "Camera": "viewer" (the free viewer camera), every camera of the output folder, and "designed
  path" once the design has two keyframes;
- image "Look through": the selected camera at time t rendered by gsdit's rasterizer at the source
  resolution, sent as PNG (lossless: what ``gsdit render`` writes for that camera and frame before video
  coding); idle time pre-renders the selected camera's other frames into a bounded cache
  (:mod:`gsdit.view.frames`), so scrubbing and playing show them without waiting for the rasterizer;
- buttons "Add keyframe" (the clicking browser's camera and focal length, at the current frame; a frame
  holds one keyframe, so adding at a keyed frame moves that key), "Delete keyframe", dropdown
  "Interpolation" (linear, spline, slerp), number "Keyframe time" (source time of the selected keyframe:
  the keyframe at the current frame, else the last one added or changed);
- text "Path name" (default "designed"), dropdown "Save format" (gsdit, nerfstudio, camera-path,
  realestate10k), button "Save path" (``OUT/<name>.<ext>``, :mod:`gsdit.view.writes`), button "Render path"
  (``OUT/<name>/`` in a background thread), and a text "Status" ("saved designed.trajectory.json",
  "rendering 12/49", "rendered designed", "error: ...").

The scene: the field at time t as a point cloud (:data:`gsdit.view.scene.MAX_POINTS` at most), the source
camera(s), every output camera as a coloured path of frustums, and the designed path with its keyframes
(click a keyframe's frustum to go to its frame).
"""

from __future__ import annotations

import concurrent.futures
import logging
import threading
import time
from pathlib import Path

import numpy as np
import viser
import viser.transforms as vtf

from gsdit.camera import Trajectory
from gsdit.errors import InputError
from gsdit.field import render_field
from gsdit.view.design import INTERPOLATIONS, PathDesign
from gsdit.view.draw import SceneDrawer
from gsdit.view.frames import CACHE_MB, FrameCache, frame_key, prefetch_order
from gsdit.view.ports import free_port
from gsdit.view.scene import (
    MAX_POINTS,
    camera_color,
    point_subset,
    to_source,
    world_poses,
)
from gsdit.view.sources import ViewSource
from gsdit.view.writes import SAVE_FORMATS, OutputFolder

__all__ = ["ViewerApp", "VIEWER", "DESIGNED"]

log = logging.getLogger(__name__)

CLOUD_DELAY_S = 0.25
"""Pause in look-through requests after which the point cloud of the new time is sent."""
VIEWER = "viewer"
DESIGNED = "designed path"


class ViewerApp:
    """The page for one :class:`~gsdit.view.sources.ViewSource` (module docstring), and its Python API."""

    def __init__(
        self,
        source: ViewSource,
        host: str = "127.0.0.1",
        port: int = 8080,
        prefetch: bool = True,
        cache_mb: int = CACHE_MB,
    ) -> None:
        """``prefetch``: render the selected camera's other frames while idle; ``cache_mb``: the bound of
        the rendered-frame cache (0: no cache, every look-through is rendered on request)."""
        self.source = source
        self.prefetch = bool(prefetch) and cache_mb > 0
        self.cache = FrameCache(int(cache_mb) << 20)
        self.folder = OutputFolder(source)
        self.design = PathDesign(source.num_frames, source.K, posed=source.src_c2w is not None)
        self.t = 0
        self.camera = VIEWER
        self.path_name = "designed"
        self.save_format = "gsdit"
        self.selected: int | None = None
        self.requested_port = port
        self.host = host
        self.port = free_port(host, port)
        self._subset = point_subset(source.field.num_gaussians, MAX_POINTS)
        self._lock = threading.RLock()
        self._jobs = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="gsdit-render")
        self._stopped = threading.Event()
        self._wake = threading.Condition()
        self._pending = False
        self._cloud_pending = False
        self._last_request = 0.0  # time.monotonic() of the latest look-through request
        self._queue: tuple[str, list[int]] = (VIEWER, [])  # frames still to pre-render, and their camera
        self._job: concurrent.futures.Future | None = None
        p0 = source.field.positions[0]
        z = p0[:, 2][np.isfinite(p0[:, 2]) & (p0[:, 2] > 0)]
        self.scene_depth = float(np.median(z)) if z.size else 1.0
        self.viewer_c2w = world_poses(Trajectory(np.eye(4)), None)[0]
        if source.src_c2w is not None:
            self.viewer_c2w = np.asarray(source.src_c2w[0], dtype=np.float64).copy()
        self.viewer_K = np.asarray(source.K, dtype=np.float64).copy()
        self.server = viser.ViserServer(host=host, port=self.port, label="gsdit view", verbose=False)
        self.port = self.server.get_port()
        self.drawer = SceneDrawer(self.server, source, self.scene_depth)
        self._build_gui()
        self._draw_static_scene()
        self._draw_time()
        self._worker = threading.Thread(target=self._look_worker, name="gsdit-look", daemon=True)
        self._worker.start()
        self._player = threading.Thread(target=self._play_loop, name="gsdit-play", daemon=True)
        self._player.start()
        self.request_look()

    # ----- the Python API (mirrors the page) -----

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    def stop(self) -> None:
        """Stop the page's threads and the server (a running render job finishes first)."""
        if self._stopped.is_set():
            return
        self._stopped.set()
        with self._wake:
            self._wake.notify_all()
        self._jobs.shutdown(wait=True, cancel_futures=True)
        for thread in (self._worker, self._player):
            thread.join(timeout=10.0)
        self.server.stop()

    def camera_names(self) -> list[str]:
        names = [VIEWER, *self.source.cameras]
        return names + [DESIGNED] if len(self.design) >= 2 else names

    def set_time(self, t: int) -> None:
        t = int(t)
        if not 0 <= t < self.source.num_frames:
            raise InputError(f"Time {t} outside the clip's 0..{self.source.num_frames - 1}")
        with self._lock:
            if t == self.t and self.gui_time.value == t:
                return
            self.t = t
            self.gui_time.value = t
            self._select_key_at(t)
            self._cloud_pending = True  # drawn by the look worker, after the image: the image goes first
        self.request_look()

    def select_camera(self, name: str) -> None:
        if name not in self.camera_names():
            raise InputError(f"Camera {name!r} is not one of {', '.join(self.camera_names())}")
        with self._lock:
            self.camera = name
            self.gui_camera.value = name
        self.request_look()

    def set_viewer_camera(self, c2w: np.ndarray, K: np.ndarray | None = None) -> None:
        """The free viewer camera: a world pose (OpenCV axes) and intrinsics at the source resolution."""
        with self._lock:
            self.viewer_c2w = np.asarray(c2w, dtype=np.float64).copy()
            if K is not None:
                self.viewer_K = np.asarray(K, dtype=np.float64).copy()
        if self.camera == VIEWER:
            self.request_look()

    def trajectory_of(self, name: str, t: int | None = None) -> Trajectory:
        """The camera ``name``; the free viewer camera is a one-frame trajectory at time t (default now)."""
        if name == VIEWER:
            t = self.t if t is None else int(t)
            rel = to_source(self.viewer_c2w, t, self.source.src_c2w)
            return Trajectory(rel[None], self.viewer_K[None], np.array([float(t)]), "relative", VIEWER)
        if name == DESIGNED:
            return self.design.trajectory(self.path_name)
        if name not in self.source.cameras:
            raise InputError(f"Camera {name!r} is not one of {', '.join(self.camera_names())}")
        return self.source.cameras[name]

    def frame_of(self, traj: Trajectory, t: float) -> int:
        """The output frame of ``traj`` shown at source time ``t``: frame t, or for a re-timed camera the
        first frame whose source time is nearest t."""
        if traj.time is None and len(traj) == self.source.num_frames:
            return int(t)
        return int(np.argmin(np.abs(traj.source_times() - t)))

    def look_through(self, t: int | None = None, camera: str | None = None) -> np.ndarray:  # [H, W, 3]
        """The selected camera (or ``camera``) at time t (or ``t``) as ``gsdit render`` renders it."""
        with self._lock:
            t = self.t if t is None else int(t)
            name = self.camera if camera is None else camera
            key, one = self._one_frame(name, t)
        return self._look(key, one).copy()

    def _one_frame(self, name: str, t: int) -> tuple[bytes, Trajectory]:
        """The cache key and the one-frame trajectory of camera ``name`` at source time t (under the lock)."""
        traj = self.trajectory_of(name, t)
        src = self.source
        j = 0 if name == VIEWER else self.frame_of(traj, t)
        rel = traj.camera_from_source(src.src_c2w)[j]
        K = traj.intrinsics(src.K)[j]
        time_ = traj.source_times()[j : j + 1]
        return frame_key(rel, K, time_[0]), Trajectory(rel[None], K[None], time_, "relative", traj.name)

    def _look(self, key: bytes, one: Trajectory) -> np.ndarray:  # [H, W, 3] read-only when cached
        img = self.cache.get(key)
        if img is None:
            img = render_field(self.source.field, one).rgb_uint8()[0]
            self.cache.put(key, img)
        return img

    def add_keyframe(self, c2w: np.ndarray | None = None, K: np.ndarray | None = None) -> int:
        """Add the camera ``c2w`` (default: the viewer camera) with ``K`` (default: the viewer's) as the
        keyframe of the current frame; returns its index."""
        with self._lock:
            if c2w is None:
                c2w, K = self.viewer_c2w, self.viewer_K if K is None else K
            self.selected = self.design.add(self.t, c2w, K)
        self._design_changed()
        return self.selected

    def delete_keyframe(self, index: int | None = None) -> None:
        with self._lock:
            index = self.selected if index is None else index
            if index is None:
                raise InputError("no keyframe selected: go to a keyframe's frame first")
            self.design.delete(index)
            self.selected = len(self.design) - 1 if len(self.design) else None
        self._design_changed()

    def set_interpolation(self, name: str) -> None:
        with self._lock:
            self.design.set_interpolation(name)
            self.gui_interp.value = name
        self._design_changed()

    def set_keyframe_time(self, time_: float, index: int | None = None) -> None:
        with self._lock:
            index = self.selected if index is None else index
            if index is None:
                raise InputError("no keyframe selected: add one first")
            self.design.set_time(index, float(time_))
            self.gui_key_time.value = float(time_)
        self._design_changed()

    def save_path(self, name: str | None = None, fmt: str | None = None) -> Path:
        """Write the designed path as ``OUT/<name>.<ext>`` (:mod:`gsdit.view.writes`); returns the path."""
        name = self.path_name if name is None else name
        fmt = self.save_format if fmt is None else fmt
        with self._lock:
            traj = self.design.trajectory(name)
        path = self.folder.save_path(traj, name, fmt)
        self._status(f"saved {path.relative_to(self.folder.root).as_posix()}")
        return path

    def render_path(self, name: str | None = None) -> concurrent.futures.Future:
        """Render the designed path into ``OUT/<name>/`` in the background; the future gives the folder."""
        name = self.path_name if name is None else name
        with self._lock:
            traj = self.design.trajectory(name)
            self.folder.target(name)  # a bad name fails now, in the caller's thread
        self._job = self._jobs.submit(self._render_job, traj, name)
        return self._job

    # ----- the page -----

    def _status(self, text: str) -> None:
        self.gui_status.value = text

    def _build_gui(self) -> None:
        gui, T = self.server.gui, self.source.num_frames
        self.gui_time = gui.add_slider("Time", min=0, max=max(T - 1, 1), step=1, initial_value=0)
        self.gui_play = gui.add_checkbox("Play", initial_value=False)
        self.gui_camera = gui.add_dropdown("Camera", self.camera_names(), initial_value=VIEWER)
        blank = np.zeros((self.source.height, self.source.width, 3), np.uint8)
        self.gui_image = gui.add_image(blank, label="Look through", format="png")
        self.gui_add = gui.add_button("Add keyframe")
        self.gui_delete = gui.add_button("Delete keyframe")
        self.gui_interp = gui.add_dropdown("Interpolation", INTERPOLATIONS, initial_value="spline")
        self.gui_key_time = gui.add_number("Keyframe time", initial_value=0.0, min=0.0, max=T - 1.0, step=0.1)
        self.gui_name = gui.add_text("Path name", initial_value=self.path_name)
        self.gui_format = gui.add_dropdown("Save format", SAVE_FORMATS, initial_value=self.save_format)
        self.gui_save = gui.add_button("Save path")
        self.gui_render = gui.add_button("Render path")
        self.gui_status = gui.add_text("Status", initial_value="ready", disabled=True)

        def guarded(fn):
            def cb(event) -> None:
                try:
                    fn(event)
                except InputError as e:
                    self._status(f"error: {e}")

            return cb

        self.gui_time.on_update(guarded(lambda e: self.set_time(int(round(self.gui_time.value)))))
        self.gui_camera.on_update(guarded(lambda e: self.select_camera(self.gui_camera.value)))
        self.gui_add.on_click(guarded(self._on_add))
        self.gui_delete.on_click(guarded(lambda e: self.delete_keyframe()))
        self.gui_interp.on_update(guarded(lambda e: self.set_interpolation(self.gui_interp.value)))
        self.gui_key_time.on_update(guarded(self._on_key_time))
        self.gui_name.on_update(lambda e: setattr(self, "path_name", self.gui_name.value))
        self.gui_format.on_update(lambda e: setattr(self, "save_format", self.gui_format.value))
        self.gui_save.on_click(guarded(lambda e: self.save_path()))
        self.gui_render.on_click(guarded(lambda e: self.render_path()))
        self.server.on_client_connect(self._on_connect)
        c2w, cam = self.viewer_c2w, self.server.initial_camera  # a new page starts at the source camera
        cam.position = tuple(c2w[:3, 3])
        cam.look_at = tuple(c2w[:3, 3] + c2w[:3, 2] * self.scene_depth)
        cam.up = tuple(-c2w[:3, 1])
        cam.fov = float(2.0 * np.arctan(0.5 * self.source.height / self.source.K[1, 1]))

    def _on_connect(self, client) -> None:
        @client.camera.on_update
        def _(cam) -> None:
            self.set_viewer_camera(*self._client_camera(cam))

    def _client_camera(self, cam) -> tuple[np.ndarray, np.ndarray]:
        c2w = np.eye(4)
        c2w[:3, :3] = vtf.SO3(np.asarray(cam.wxyz)).as_matrix()
        c2w[:3, 3] = cam.position
        K = np.asarray(self.source.K, dtype=np.float64).copy()
        fy = 0.5 * self.source.height / np.tan(0.5 * float(cam.fov))
        K[:2, :2] *= fy / K[1, 1]
        return c2w, K

    def _on_add(self, event) -> None:
        if event.client is not None:
            self.set_viewer_camera(*self._client_camera(event.client.camera))
        self.add_keyframe()
        self._status(f"keyframe at frame {self.t} ({len(self.design)} in all)")

    def _on_key_time(self, event) -> None:
        if self.selected is None or self.selected >= len(self.design):
            return
        if float(self.gui_key_time.value) != self.design.keyframes[self.selected].source_time():
            self.set_keyframe_time(float(self.gui_key_time.value))

    def _select_key_at(self, t: int) -> None:
        frames = [k.frame for k in self.design.keyframes]
        if t in frames:
            self.selected = frames.index(t)
            self.gui_key_time.value = self.design.keyframes[self.selected].source_time()

    def _design_changed(self) -> None:
        with self._lock:
            names = self.camera_names()
            if self.camera not in names:
                self.camera = VIEWER
            self.gui_camera.options = names
            self.gui_camera.value = self.camera
            if self.selected is not None and self.selected < len(self.design):
                self.gui_key_time.value = self.design.keyframes[self.selected].source_time()
        self._draw_design()
        if self.camera == DESIGNED:
            self.request_look()

    def _render_job(self, traj: Trajectory, name: str) -> Path:
        try:
            self._status(f"rendering 0/{len(traj)}")
            step = lambda d, n: self._status(f"rendering {d}/{n}")  # noqa: E731
            folder = self.folder.render_path(traj, name, on_frame=step)
        except Exception as e:
            self._status(f"error: {e}")
            raise
        with self._lock:
            self.source.cameras[name] = traj
        self._draw_path(f"/cameras/{name}", traj, camera_color(len(self.source.cameras) - 1))
        self._design_changed()
        self._status(f"rendered {folder.relative_to(self.folder.root).as_posix()}")
        return folder

    # ----- background threads -----

    def request_look(self) -> None:
        with self._wake:
            self._pending = True
            self._last_request = time.monotonic()
            self._wake.notify()

    def _look_worker(self) -> None:
        """Serves the latest look-through request first; the point cloud of a new time is sent once the
        requests have paused for CLOUD_DELAY_S (while a slider moves, only the image travels to the page);
        otherwise idle time pre-renders the selected camera's other frames, one per turn, unless a render
        job runs (the job gets the cores)."""
        while not self._stopped.is_set():
            with self._wake:
                if not self._pending and not self._stopped.is_set():
                    wait = 1.0
                    if self._cloud_pending:
                        wait = max(0.0, self._last_request + CLOUD_DELAY_S - time.monotonic())
                    if self._queue[1] and self._idle():
                        wait = 0.0  # pre-render (also while the cloud's pause runs)
                    if wait > 0.0:
                        self._wake.wait(timeout=wait)
                pending, self._pending = self._pending, False
            if self._stopped.is_set():
                return
            if pending:
                try:
                    with self._lock:
                        name, t = self.camera, self.t
                        key, one = self._one_frame(name, t)
                    img = self._look(key, one)
                    self.gui_image.image = img
                    self.server.flush()  # send now, not at the end of viser's 1/60 s message window
                    if self.prefetch:  # only what fits beside this frame: never push the nearest ones out
                        fits = self.cache.max_bytes // max(img.nbytes, 1) - 1
                        self._queue = (name, prefetch_order(t, self.source.num_frames)[: max(fits, 0)])
                except InputError as e:
                    self._status(f"error: {e}")
                except Exception as e:  # the page must keep its worker: report, do not die
                    log.exception("look-through failed")
                    self._queue = (VIEWER, [])
                    self._status(f"error: {type(e).__name__}: {e}")
                continue
            with self._lock:
                due = self._cloud_pending and time.monotonic() >= self._last_request + CLOUD_DELAY_S
                if due:
                    self._cloud_pending = False
            if due:
                self._draw_time()
            elif self._queue[1] and self._idle():
                self._prefetch_one()

    def _idle(self) -> bool:
        return self._job is None or self._job.done()

    def _prefetch_one(self) -> None:
        """Render the next uncached frame of the queue (cached ones are skipped at no cost)."""
        name, frames = self._queue
        while frames:
            t = frames.pop(0)
            try:
                with self._lock:
                    if name != self.camera:  # the camera changed: its request refills the queue
                        frames.clear()
                        return
                    key, one = self._one_frame(name, t)
            except InputError:
                frames.clear()
                return
            if key not in self.cache:
                try:
                    self._look(key, one)
                except Exception:  # a frame nobody asked for: drop the queue, keep the worker
                    log.exception("pre-rendering frame %d of %s failed", t, name)
                    frames.clear()
                return

    def _play_loop(self) -> None:
        while not self._stopped.wait(1.0 / max(self.source.fps, 1.0)):
            if self.gui_play.value and self.source.num_frames > 1:
                self.set_time((self.t + 1) % self.source.num_frames)

    # ----- the scene (drawn by gsdit.view.draw) -----

    def _draw_path(self, root: str, traj: Trajectory, color) -> None:
        self.drawer.path(root, traj, color)

    def _draw_static_scene(self) -> None:
        self.drawer.static_scene(self.source.cameras)

    def _draw_time(self) -> None:
        self.drawer.field_at(self.t, self._subset)

    def _draw_design(self) -> None:
        self.drawer.design(self.design, self.path_name, self.set_time)
