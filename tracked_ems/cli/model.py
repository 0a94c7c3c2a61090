"""``tracked-ems model``: export the effective powertrain model (maps after scaling, limits, sources)."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("model", help="write the effective model (maps, limits, sources) as JSON")
    parser.add_argument("--json", required=True, help="output JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tracked_ems.cli.common import write_json
    from tracked_ems.model.export import model_mapping
    from tracked_ems.model.powertrain import load_powertrain

    write_json(args.json, model_mapping(load_powertrain()))
    print(f"wrote {args.json}")
    return 0
