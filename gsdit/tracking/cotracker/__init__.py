"""CoTracker3 (Karaev et al. 2024) as an optional sparse source for the D3D-PT initialisation.

An independent PyTorch implementation of the CoTracker3 point tracker ("CoTracker3: Simpler and Better
Point Tracking by Pseudo-Labelling Real Videos") whose module and parameter names and shapes follow the
official ``CoTrackerThreeOffline`` / ``CoTrackerThreeOnline`` state dicts, so the released checkpoints
``scaled_offline.pth`` / ``scaled_online.pth`` load strictly (:func:`load_cotracker3`). Nothing is
downloaded: the user supplies the file.

The network (paper §3), for queries (t_q, x_q) and a video of T frames at the model resolution:

1. Features. A CNN ``fnet`` maps every frame to L2-normalised features at 1/``stride`` resolution, and
   ``corr_levels`` - 1 average poolings make a pyramid.
2. Track features. For each query and pyramid level, the features of the (2r+1)×(2r+1) neighbourhood of
   x_q in frame t_q ("support" features).
3. Iterative update, ``iters`` times: in every frame, the 4D correlation between the query's support
   features and the (2r+1)×(2r+1) neighbourhood of the current estimate x_t — (2r+1)⁴ numbers per level —
   is embedded by ``corr_mlp``; with the visibility and confidence logits and a Fourier encoding of the
   displacements to the previous and the next frame it forms one token per (track, frame); a transformer
   alternating attention over time (per track) and over tracks (through ``num_virtual_tracks`` learnt
   virtual tracks) predicts Δx_t, Δv_t, Δc_t, and x_t ← x_t + Δx_t, v_t ← v_t + Δv_t, c_t ← c_t + Δc_t.
4. Output. Positions x_t·stride in model pixels; visibility σ(v_t) and confidence σ(c_t).

The offline model attends over all frames at once, so a query may sit at any frame and is tracked forward
and backward. The online model slides a window of S = ``window_len`` frames by S/2; each window starts
from the previous window's estimates in the overlap (it tracks forward only).

Coordinates. The model works in the integer-centred convention (the centre of pixel column j is x = j,
``grid_sample`` with ``align_corners=True``) of a video resized to ``model_resolution`` (384×512) with
align-corners bilinear interpolation, which maps pixel centre j of a W-wide frame onto j·(W'−1)/(W−1).
With our pixel-centre convention (centre of column j at x = j + 0.5, DESIGN.md) the exact conversions
are :func:`to_model_xy` and :func:`from_model_xy`.

:func:`cotracker_grid_tracks` returns the same :class:`~gsdit.tracking.init.SparseGridTracks` as
:func:`~gsdit.tracking.init.lk_grid_tracks` (same grid), so DOT's nearest-track interpolation
(:func:`~gsdit.tracking.init.nearest_dense`) works unchanged.

Modules: :mod:`.blocks` (sizes, encodings, feature CNN, update transformer), :mod:`.models` (the offline
and online networks), :mod:`.checkpoint` (:func:`load_cotracker3`), :mod:`.grid`
(:func:`cotracker_grid_tracks` and the coordinate conversions).
"""

from gsdit.tracking.cotracker.blocks import CoTracker3Config
from gsdit.tracking.cotracker.checkpoint import VARIANTS, load_cotracker3
from gsdit.tracking.cotracker.grid import cotracker_grid_tracks, from_model_xy, resize_video, to_model_xy
from gsdit.tracking.cotracker.models import CoTracker3Offline, CoTracker3Online

__all__ = [
    "VARIANTS",
    "CoTracker3Config",
    "CoTracker3Offline",
    "CoTracker3Online",
    "load_cotracker3",
    "cotracker_grid_tracks",
    "resize_video",
    "to_model_xy",
    "from_model_xy",
]
