"""Export one time step of a field as a 3D Gaussian splatting .ply (the attribute names of the 3DGS code).

Common splat viewers (SuperSplat, antimatter15/splat, the SIBR viewer) read binary little-endian PLY
files with the vertex properties ``x y z nx ny nz f_dc_0..2 opacity scale_0..2 rot_0..3``: colours as
degree-0 spherical-harmonic coefficients (c = 0.5 + C0·f_dc), opacity as a logit, scales as natural
logarithms of standard deviations, rotations as unit quaternions (w, x, y, z). Coordinates are the
source camera's at that time (OpenCV axes: y down, so viewers that assume y up show it upside down).
"""

from __future__ import annotations

import os

import numpy as np

from gsdit.field.field import PseudoGaussianField
from gsdit.io.atomic import atomic_path

__all__ = ["export_ply", "write_ply", "read_ply", "SH_C0", "PLY_PROPERTIES"]

SH_C0 = 0.28209479177387814
_PROPS = ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity"] + [
    "scale_0",
    "scale_1",
    "scale_2",
    "rot_0",
    "rot_1",
    "rot_2",
    "rot_3",
]
PLY_PROPERTIES = tuple(_PROPS)  # the vertex properties of every file, in order (all float32)


def export_ply(field: PseudoGaussianField, path: str | os.PathLike, t: int = 0) -> int:
    """Write the Gaussians alive at frame ``t``; returns how many were written."""
    g = field.frame(t)
    return write_ply(path, g.means, g.colors, g.opacities, g.scales)


def write_ply(
    path: str | os.PathLike,
    means: np.ndarray,  # [M, 3]
    colors: np.ndarray,  # [M, 3] in [0, 1]
    opacities: np.ndarray,  # [M] in (0, 1]
    scales: np.ndarray,  # [M] or [M, 3] standard deviations
    rotation: np.ndarray | None = None,  # [4] unit quaternion (w, x, y, z) of every Gaussian; None: identity
) -> int:
    """Write M Gaussians as a 3DGS .ply (atomically); returns M."""
    M = means.shape[0]
    scales = scales if scales.ndim == 2 else np.repeat(scales[:, None], 3, axis=1)
    o = np.clip(opacities, 1e-6, 1 - 1e-6)
    data = np.zeros((M, len(_PROPS)), dtype=np.float32)
    data[:, 0:3] = means
    data[:, 6:9] = (colors - 0.5) / SH_C0
    data[:, 9] = np.log(o / (1 - o))
    data[:, 10:13] = np.log(np.maximum(scales, 1e-12))
    data[:, 13:17] = [1.0, 0.0, 0.0, 0.0] if rotation is None else rotation
    header = "\n".join(
        ["ply", "format binary_little_endian 1.0", f"element vertex {M}"]
        + [f"property float {p}" for p in _PROPS]
        + ["end_header", ""]
    )
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(data.astype("<f4").tobytes())
    return M


def read_ply(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a binary little-endian float PLY written by :func:`export_ply` (or 3DGS) into named columns."""
    with open(path, "rb") as f:
        names, count = [], 0
        line = f.readline().strip()
        if line != b"ply":
            raise ValueError(f"{path}: not a PLY file")
        while True:
            line = f.readline().strip()
            if line.startswith(b"element vertex"):
                count = int(line.split()[-1])
            elif line.startswith(b"property float"):
                names.append(line.split()[-1].decode())
            elif line.startswith(b"format") and b"binary_little_endian" not in line:
                raise ValueError(f"{path}: only binary_little_endian PLY is supported")
            elif line == b"end_header":
                break
            elif not line:
                raise ValueError(f"{path}: truncated PLY header")
        data = np.frombuffer(f.read(count * len(names) * 4), dtype="<f4").reshape(count, len(names))
    return {n: data[:, i] for i, n in enumerate(names)}
