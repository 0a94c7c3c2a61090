"""The ``tracked-ems`` command: one sub-command per module in this package.

Each module exposes ``register(subparsers)`` which adds its parser and sets
``func=run``; heavy imports (torch, scipy) happen inside ``run`` so ``--help`` is fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from tracked_ems.errors import InputError

COMMANDS = ("simulate", "model", "evaluate", "bench", "derive-maps", "make-scenarios", "train", "predict-eval", "plan",
            "replay", "params", "record-graph", "batch")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tracked-ems", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"tracked_ems.cli.{name.replace('-', '_')}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        result = args.func(args)
    except (InputError, OSError) as exc:
        print(f"tracked-ems {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
