"""Dense 3D point tracking (D3D-PT) and its baselines."""

from gsdit.tracking.tracks import Tracks, load_tracks, save_tracks

__all__ = ["Tracks", "load_tracks", "save_tracks"]
