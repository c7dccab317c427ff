"""``egocp synth``: write the synthetic egocentric-kitchen dataset (needs ``egocp[vision]``)."""

from __future__ import annotations

import time
from pathlib import Path

from egocp.cli import HelpFormatter

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Add ``synth`` to the ``egocp`` parser's subcommands."""
    y = sub.add_parser("synth", help="generate the synthetic egocentric-kitchen dataset",
                       description="Generate the synthetic egocentric-kitchen dataset in the EPIC-Fields layout.",
                       formatter_class=HelpFormatter)
    y.add_argument("--root", default="data/synthetic", help="output folder (EPIC-Fields layout)")
    y.add_argument("--participants", nargs="+", metavar="PID",
                   help="subset of P01..P12 (default: all twelve)")
    y.add_argument("--frames", type=int, default=20000, help="frames per participant (>= 200)")
    y.add_argument("--size", type=int, nargs=2, default=(228, 128), metavar=("W", "H"),
                   help="rendered frame size in pixels")
    y.add_argument("--seed", type=int, default=0, help="seed of the world, the motion and the textures")
    y.add_argument("--no-render", action="store_true",
                   help="write poses only; frames then render on demand (default: render JPEG frames)")


def run(args) -> int:
    """Generate the dataset; returns 0."""
    from egocp.data.synthetic import make_synthetic

    root = Path(args.root)
    if root.exists() and not root.is_dir():
        raise OSError(f"--root {args.root}: is a file, not a folder")
    t0 = time.time()
    try:
        meta = make_synthetic(args.root, participants=args.participants, frames=args.frames,
                              image_size=tuple(args.size), seed=args.seed, render=not args.no_render)
    except ValueError as exc:   # the library names its arguments; the user typed options
        text = str(exc)
        for arg, option in (("participants", "--participants"), ("frames", "--frames"), ("seed", "--seed"),
                            ("image_size", "--size")):
            if text.startswith(f"{arg}:"):
                text = option + text[len(arg):]
        raise ValueError(text) from None
    print(f"wrote the synthetic dataset to {args.root} ({meta.name}) in {time.time() - t0:.1f} s")
    return 0
