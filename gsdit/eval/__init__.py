"""Evaluation: TAP-Vid and TAPVid-3D point-tracking metrics, image metrics and benchmark readers.

- :func:`compute_tapvid_metrics` (:mod:`gsdit.eval.tapvid`) and :func:`compute_tapvid3d_metrics`
  (:mod:`gsdit.eval.tapvid3d`) reproduce the official TAP-Vid / TAPVid-3D metric functions: same
  arguments, shapes, conventions and keys.
- :mod:`gsdit.eval.image`: PSNR, SSIM (scikit-image's Gaussian variant, optionally masked), LPIPS when
  the optional ``lpips`` package and its weights are present.
- :mod:`gsdit.eval.datasets`: readers of the official benchmark files (TAP-Vid pickles, TAPVid-3D npz);
  pickled data goes through the restricted unpickler of :mod:`gsdit.eval.safe_pickle`.

The benchmarks behind ``gsdit eval`` (imported from their modules, not from here):
:mod:`gsdit.eval.videos` (the data sources as query videos), :mod:`gsdit.eval.tracking_runner`
(:func:`~gsdit.eval.tracking_runner.eval_tracking`), :mod:`gsdit.eval.novel_view`
(:func:`~gsdit.eval.novel_view.eval_novel_view`), :mod:`gsdit.eval.repair`
(:func:`~gsdit.eval.repair.eval_repair`: guidance, Telea and GS-DiT against true novel views, its report in
:mod:`gsdit.eval.repair_report`) and :mod:`gsdit.eval.report` (the typed ``TrackingReport`` /
``NovelViewReport``: JSON, tables, plots).
"""

from gsdit.eval.datasets import (
    TapVid3DSample,
    iter_tapvid_pickle,
    load_tapvid3d_npz,
    sample_queries_first,
    sample_queries_strided,
    tapvid3d_eval_scale,
)
from gsdit.eval.image import LPIPSUnavailable, lpips_distance, psnr, ssim
from gsdit.eval.tapvid import compute_tapvid_metrics, continuous_to_raster, raster_to_continuous
from gsdit.eval.tapvid3d import compute_tapvid3d_metrics

__all__ = [
    "compute_tapvid_metrics",
    "compute_tapvid3d_metrics",
    "continuous_to_raster",
    "raster_to_continuous",
    "psnr",
    "ssim",
    "lpips_distance",
    "LPIPSUnavailable",
    "iter_tapvid_pickle",
    "sample_queries_first",
    "sample_queries_strided",
    "load_tapvid3d_npz",
    "tapvid3d_eval_scale",
    "TapVid3DSample",
]
