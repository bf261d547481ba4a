"""Input/output: the Clip type, video files and frame folders, preprocessing, intrinsics inputs, atomic writes
and output checks."""

from gsdit.io.atomic import atomic_dir, atomic_path
from gsdit.io.clip import Clip
from gsdit.io.frames import (
    list_frames,
    masks_for_clip,
    read_frame_folder,
    read_masks,
    select_indices,
    write_frames,
)
from gsdit.io.outputs import check_output_file, check_writable_dir
from gsdit.io.preprocess import Geometry, preprocess_geometry
from gsdit.io.video import DecodedVideo, decode_video, load_clip, read_video, write_video

__all__ = [
    "Clip",
    "atomic_path",
    "atomic_dir",
    "read_video",
    "decode_video",
    "DecodedVideo",
    "write_video",
    "write_frames",
    "read_frame_folder",
    "read_masks",
    "masks_for_clip",
    "check_output_file",
    "check_writable_dir",
    "list_frames",
    "select_indices",
    "load_clip",
    "Geometry",
    "preprocess_geometry",
]
