"""``tracked-ems derive-maps``: rebuild tracked_ems/data/maps from the public ADVISOR data."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    from tracked_ems.model.derive_maps import MAPS_DIR, SHARED_DATA

    parser = subparsers.add_parser("derive-maps", help="derive the shipped component tables from ../shared/data")
    parser.add_argument("--data", type=Path, default=SHARED_DATA, help="the shared data folder")
    parser.add_argument("--out", type=Path, default=MAPS_DIR, help="where to write the tables")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tracked_ems.model.derive_maps import write_maps
    from tracked_ems.model.params import load_powertrain_params

    write_maps(args.data, args.out, load_powertrain_params())
    print(f"wrote derived maps to {args.out}")
    return 0
