"""Procedural dynamic scenes with exact ground truth: the embedded default input of the demo.

``make_scene(seed)`` builds a textured room (ground id 0, backdrop id 1) with moving spheres and boxes
(ids 2..) and a moving camera; ``render_scene`` ray-casts RGB, metric z-depth, id maps and local hit
points for the source path or any other cameras and times; ``scene_clip`` wraps the source video as a
:class:`gsdit.io.clip.Clip`. Nothing is compiled at import time: the numba kernels compile (and are
cached on disk) on first use.
"""

from gsdit.synth.generator import make_scene
from gsdit.synth.raycast import SceneRender, raycast, raycast_pixels, render_scene, scene_clip
from gsdit.synth.scene import CameraPath, Scene, SceneObject, look_at, rotvec_to_matrix

__all__ = [
    "CameraPath",
    "Scene",
    "SceneObject",
    "SceneRender",
    "look_at",
    "make_scene",
    "raycast",
    "raycast_pixels",
    "render_scene",
    "rotvec_to_matrix",
    "scene_clip",
]
