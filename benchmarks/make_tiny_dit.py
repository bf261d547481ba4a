"""Save a complete tiny GS-DiT pipeline directory (random weights) so ``gsdit generate --dit DIR`` runs here.

    python benchmarks/make_tiny_dit.py --out outputs/tiny_dit

Its output is noise: it proves the wiring (load → encode guidance → denoise → decode), not the model.
Guidance videos for it need 4k+1 frames and sizes that are multiples of 16.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

try:
    import gsdit  # noqa: F401
except ImportError:  # running from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gsdit.dit.tiny import TinySpec, save_tiny_gsdit


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", required=True, type=Path, help="directory to write (replaced if it exists)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random weights")
    parser.add_argument("--layers", type=int, default=2, help="transformer blocks")
    parser.add_argument("--rope", action="store_true", help="3D rotary embeddings (CogVideoX-5b style)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    spec = TinySpec(num_layers=args.layers, rotary=args.rope, head_dim=16 if args.rope else 8)
    out = save_tiny_gsdit(args.out, spec, seed=args.seed)
    logging.getLogger("make_tiny_dit").info("wrote tiny GS-DiT pipeline to %s", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
