"""What the viewer draws in viser's 3D scene: the field at time t, the source path, every output camera as
a coloured path of frustums, and the designed path with its keyframes (:mod:`gsdit.view.scene` holds the
geometry; this module only talks to viser)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser
import viser.transforms as vtf

from gsdit.camera import Trajectory
from gsdit.view.design import PathDesign
from gsdit.view.scene import camera_color, path_indices, point_cloud, world_poses
from gsdit.view.sources import ViewSource

__all__ = ["SceneDrawer"]


class SceneDrawer:
    """Draws one :class:`~gsdit.view.sources.ViewSource` into ``server``'s scene; ``scene_depth`` (metres,
    the median depth of frame 0) sizes frustums and points."""

    def __init__(self, server: viser.ViserServer, source: ViewSource, scene_depth: float) -> None:
        self.server, self.source, self.scene_depth = server, source, scene_depth

    def frustum(self, name: str, c2w: np.ndarray, K: np.ndarray, color, scale: float, **kw):
        H, W = self.source.height, self.source.width
        fov = 2.0 * np.arctan(0.5 * H / K[1, 1])
        return self.server.scene.add_camera_frustum(
            name,
            fov=float(fov),
            aspect=W / H,
            scale=scale,
            color=color,
            wxyz=vtf.SO3.from_matrix(c2w[:3, :3]).wxyz,
            position=c2w[:3, 3],
            thickness=2.0,
            thickness_units="screen",
            **kw,
        )

    def path(self, root: str, traj: Trajectory, color, keys: list[int] | None = None) -> None:
        poses = world_poses(traj, self.source.src_c2w)
        Ks = traj.intrinsics(self.source.K)
        for j in path_indices(len(traj)) if keys is None else keys:
            self.frustum(f"{root}/f{j}", poses[j], Ks[j], color, 0.06 * self.scene_depth)
        if len(poses) > 1:
            seg = np.stack([poses[:-1, :3, 3], poses[1:, :3, 3]], axis=1).astype(np.float32)
            self.server.scene.add_line_segments(
                f"{root}/path", seg, color, thickness=2.0, thickness_units="screen"
            )

    def static_scene(self, cameras: dict[str, Trajectory]) -> None:
        """The up direction, the source camera's path (grey) and every output camera (palette colours)."""
        src, scene = self.source, self.server.scene
        up = -(np.eye(4) if src.src_c2w is None else src.src_c2w[0])[:3, 1]
        scene.set_up_direction(tuple(float(v) for v in up))
        source_path = Trajectory(np.eye(4)[None].repeat(src.num_frames, 0), name="source")
        if src.src_c2w is not None:
            source_path = Trajectory(src.src_c2w, mode="global", name="source")
        self.path("/source", source_path, (90, 90, 90))
        for i, (name, traj) in enumerate(cameras.items()):
            self.path(f"/cameras/{name}", traj, camera_color(i))

    def field_at(self, t: int, subset: np.ndarray) -> None:
        """The field at time t as a point cloud of the Gaussians ``subset`` (indices)."""
        src = self.source
        cloud = point_cloud(src.field, t, src.src_c2w, subset)
        size = self.scene_depth / float(src.K[0, 0])  # about a source pixel
        self.server.scene.add_point_cloud("/field", cloud.points, cloud.colors, point_size=size)

    def design(self, design: PathDesign, name: str, go_to: Callable[[int], None]) -> None:
        """The designed path (yellow) and its keyframes (orange; a click calls ``go_to(frame)``)."""
        scene = self.server.scene
        scene.remove_by_name("/designed")
        if not len(design):
            return
        traj = design.trajectory(name)
        self.path("/designed", traj, (255, 200, 0), keys=[])
        poses, Ks = world_poses(traj, self.source.src_c2w), traj.intrinsics(self.source.K)
        for i, k in enumerate(design.keyframes):
            j = k.frame
            h = self.frustum(f"/designed/key{i}", poses[j], Ks[j], (255, 160, 0), 0.1 * self.scene_depth)
            h.on_click(lambda e, f=k.frame: go_to(f))
