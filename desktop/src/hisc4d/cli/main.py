"""Entry point of `hisc4d`: dispatches to one module per verb; user errors become one line and exit code 2."""

from __future__ import annotations

import argparse
import sys

from hisc4d import __version__
from hisc4d.cli import body, mocap, ouster, sim
from hisc4d.cli import eval as eval_verb, sync
from hisc4d.cli import map as map_verb
from hisc4d.cli import export, localize, refine, render, view
from hisc4d.errors import HiscError

VERBS = [sim, ouster, mocap, body, sync, map_verb, localize, refine, export, render, view, eval_verb]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hisc4d",
        description="HiSC4D desktop refiner: turn a capture of the backpack rig into SMPL motion in a 3-D map.",
    )
    parser.add_argument("--version", action="version", version=f"hisc4d {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for verb in VERBS:
        verb.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except HiscError as exc:
        print(f"hisc4d: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hisc4d: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
