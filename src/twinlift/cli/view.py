"""``twinlift view`` and ``twinlift export``: animations, the HTML replay and CSV files of a run.

``twinlift view RUN.h5 [--gif FILE] [--mp4 FILE] [--html FILE] [--speed X] [--fps N] [--force]``
    Animation (GIF always; MP4 where ffmpeg is installed) and the self-contained HTML 3-D
    replay. Without an output option it writes ``RUN.gif`` and ``RUN.html`` beside the archive.
``twinlift export RUN.h5 --csv DIR [--force]``
    CSV files for spreadsheets (see :mod:`twinlift.export`).

Neither overwrites: an output file (or, for ``export``, a CSV file in ``DIR``) that exists
already is refused before any work, naming it, unless ``--force``.

Exit codes as for every subcommand: 0 success; 2 bad input (an unreadable archive, a bad
option, an output that exists without ``--force``, or ``--mp4`` without ffmpeg — the other
outputs asked for are still written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from twinlift.cli.argtypes import positive_float, positive_int
from twinlift.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    add_force_option,
    refuse_overwrite,
    refuse_overwrite_file,
)


def add_view_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``view`` to the CLI's subparsers; returns its parser."""
    from twinlift.viz.animate import MAX_FRAMES

    p = subparsers.add_parser(
        "view", help="animation (GIF, MP4) and self-contained HTML 3-D replay of a run archive",
        description="Animate a run: the rod, the cables coloured by tension, the quadrotors "
        "(rotor discs in their body planes), the desired path and a trail. Without --gif, "
        "--mp4 or --html, writes RUN.gif and RUN.html beside the archive.")
    p.add_argument("run", type=Path, help="run archive (run.h5)")
    p.add_argument("--gif", type=Path, metavar="FILE", help="animated GIF (always available)")
    p.add_argument("--mp4", type=Path, metavar="FILE", help="MP4 video (needs ffmpeg)")
    p.add_argument("--html", type=Path, metavar="FILE",
                   help="self-contained HTML replay (plotly, opens offline)")
    p.add_argument("--speed", type=positive_float, default=1.0, metavar="X",
                   help="playback speed, simulated seconds per second (default 1)")
    p.add_argument("--fps", type=positive_float, default=None, metavar="N",
                   help="frames per second (default 12 for GIF, 15 for HTML, 30 for MP4)")
    p.add_argument("--max-frames", type=positive_int, default=MAX_FRAMES, metavar="N",
                   help=f"at most this many frames; the frame rate is lowered to fit "
                   f"(default {MAX_FRAMES})")
    add_force_option(p, "output files that exist already")
    p.set_defaults(handler=cmd_view)
    return p


def add_export_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``export`` to the CLI's subparsers; returns its parser."""
    p = subparsers.add_parser("export", help="write a run archive's time series as CSV files",
                              description="CSV files for spreadsheets: states, errors, forces, "
                              "reference, quadrotors, events (header rows with units), and the "
                              "scenario as TOML.")
    p.add_argument("run", type=Path, help="run archive (run.h5)")
    p.add_argument("--csv", type=Path, required=True, metavar="DIR", help="output folder")
    add_force_option(p, "the CSV files already in the output folder")
    p.set_defaults(handler=cmd_export)
    return p


def _size(path: Path) -> str:
    """A file's size for people: ``830 kB``, ``1.4 MB``."""
    n = path.stat().st_size
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n / 1e3:.0f} kB"


def cmd_view(args) -> int:
    """Run ``twinlift view``; returns the exit code."""
    from twinlift.result import load_result
    from twinlift.viz.animate import FfmpegMissingError, frame_indices, write_gif, write_mp4
    from twinlift.viz.html import write_html

    gif, mp4, html = args.gif, args.mp4, args.html
    if gif is None and mp4 is None and html is None:
        gif, html = args.run.with_suffix(".gif"), args.run.with_suffix(".html")
    for path, option in ((html, "--html"), (gif, "--gif"), (mp4, "--mp4")):
        if path is not None:
            refuse_overwrite_file("view", path, getattr(args, "force", False), option)
    result = load_result(args.run)
    if result.t.size == 0:
        print(f"twinlift: error: {args.run}: the run has no samples to show", file=sys.stderr)
        return EXIT_BAD_INPUT
    status = EXIT_OK
    common = {"speed": args.speed, "max_frames": args.max_frames}
    for path, writer, default_fps in ((html, write_html, 15.0), (gif, write_gif, 12.0),
                                      (mp4, write_mp4, 30.0)):
        if path is None:
            continue
        fps = args.fps or default_fps
        try:
            writer(result, path, fps=fps, **common)
        except FfmpegMissingError as exc:
            print(f"twinlift: --mp4 {path}: not written: {exc}", file=sys.stderr)
            status = EXIT_BAD_INPUT
            continue
        n, used = frame_indices(result.t, args.speed, fps, args.max_frames)
        note = f", frame rate lowered to {used:.3g}/s to fit --max-frames" if used < fps else ""
        print(f"wrote {path} ({_size(path)}, {len(n)} frames at {used:.3g} fps, "
              f"{args.speed:g}x real time{note})")
    return status


def cmd_export(args) -> int:
    """Run ``twinlift export``; returns the exit code."""
    from twinlift.export import EXPORT_FILES, export_csv

    refuse_overwrite("export", args.csv, EXPORT_FILES, getattr(args, "force", False),
                     option="--csv")
    paths = export_csv(args.run, args.csv)
    print(f"wrote {len(paths)} files to {args.csv}/: " + ", ".join(p.name for p in paths))
    return EXIT_OK
