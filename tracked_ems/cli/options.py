"""Options shared by the sub-commands' parsers (imported at every ``tracked-ems`` start: keep it light)."""

from __future__ import annotations

import argparse

from tracked_ems.errors import InputError


def add_remap_option(parser: argparse.ArgumentParser, what: str = "the bag's") -> None:
    parser.add_argument(
        "--remap",
        action="append",
        default=[],
        metavar="FROM:=TO",
        help=f"read {what} topic FROM as our topic TO (repeatable; a missing input's error names the --remap)",
    )


def remaps_from_args(items: list[str]) -> dict[str, str]:
    """``FROM:=TO`` (the bag's name := ours) -> {FROM: TO}; a malformed or repeated one is an InputError."""
    out: dict[str, str] = {}
    for item in items:
        bag_name, sep, ours = item.partition(":=")
        if not sep or not bag_name or not ours or ":=" in ours:
            raise InputError(f"--remap {item!r}: expected FROM:=TO (the bag's topic := ours)")
        if bag_name in out:
            raise InputError(f"--remap {item!r}: {bag_name} is remapped twice")
        out[bag_name] = ours
    return out
