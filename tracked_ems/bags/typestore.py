"""rosbags typestore for offline bag I/O, with the ``tracked_ems_msgs`` types registered.

The types are parsed from the same ``.msg`` files that ``scripts/setup.sh`` builds into
the live C/Python typesupport, so a message recorded live (``rclpy.serialization``) and
one written or read offline with rosbags have the same CDR bytes, and the MCAP schemas
written from :func:`msgdef` let readers without our package decode the bags.

Where the ``.msg`` files are looked up, first match wins:

1. ``$TRACKED_EMS_MSG_DIR`` (a folder of ``*.msg``), if set;
2. the source tree, ``<repo>/msg_defs/msg`` next to this package;
3. ``<prefix>/share/tracked_ems_msgs/msg`` for each prefix in ``$AMENT_PREFIX_PATH``,
   then ``sys.prefix`` (where the cmake install of ``msg_defs`` puts them).
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from tracked_ems.errors import InputError

MSG_PACKAGE = "tracked_ems_msgs"
MSG_DIR_ENV = "TRACKED_EMS_MSG_DIR"
BASE_STORE = Stores.ROS2_JAZZY


def msg_dir_candidates() -> list[Path]:
    """Folders searched for our ``.msg`` files, in order (see the module docstring)."""
    candidates: list[Path] = []
    override = os.environ.get(MSG_DIR_ENV)
    if override:
        candidates.append(Path(override))
    candidates.append(Path(__file__).resolve().parents[2] / "msg_defs" / "msg")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    candidates.extend(Path(prefix) / "share" / MSG_PACKAGE / "msg" for prefix in prefixes)
    return candidates


def find_msg_dir() -> Path:
    """The first folder of :func:`msg_dir_candidates` that holds ``*.msg`` files."""
    candidates = msg_dir_candidates()
    for folder in candidates:
        if folder.is_dir() and any(folder.glob("*.msg")):
            return folder
    searched = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(f"no {MSG_PACKAGE} .msg files found; searched: {searched}")


def msg_files(msg_dir: Path | None = None) -> dict[str, Path]:
    """Our message type names (``tracked_ems_msgs/msg/Name``) mapped to their ``.msg`` file."""
    folder = find_msg_dir() if msg_dir is None else msg_dir
    files = sorted(folder.glob("*.msg"))
    if not files:
        raise FileNotFoundError(f"no .msg files in {folder}")
    return {f"{MSG_PACKAGE}/msg/{path.stem}": path for path in files}


def build_typestore(msg_dir: Path | None = None) -> Typestore:
    """A new ROS 2 Jazzy typestore with our types registered from ``msg_dir`` (or found)."""
    store = get_typestore(BASE_STORE)
    types = {}
    for typename, path in msg_files(msg_dir).items():
        try:
            types.update(get_types_from_msg(path.read_text(encoding="utf-8"), typename))
        except Exception as exc:  # rosbags raises its own parse errors
            raise InputError(f"{path}: cannot parse message definition: {exc}") from exc
    store.register(types)
    return store


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The shared typestore (Jazzy + ``tracked_ems_msgs``). Do not register into it;
    use :func:`build_typestore` for a private one."""
    return build_typestore()


def our_typenames() -> tuple[str, ...]:
    """The ``tracked_ems_msgs`` type names registered in :func:`typestore`, sorted."""
    prefix = f"{MSG_PACKAGE}/msg/"
    return tuple(sorted(name for name in typestore().fielddefs if name.startswith(prefix)))


def msgdef(typename: str) -> str:
    """ROS 2 message definition text of ``typename`` with its dependencies appended
    (the ``ros2msg`` schema encoding of MCAP / rosbag2), for any type in the store."""
    if typename not in typestore().fielddefs:
        raise InputError(f"unknown message type {typename!r} (not in the Jazzy store nor {MSG_PACKAGE})")
    text, _md5 = typestore().generate_msgdef(typename, ros_version=2)
    return text


def msgdefs() -> dict[str, str]:
    """:func:`msgdef` text for each of our types."""
    return {name: msgdef(name) for name in our_typenames()}


def type_hash(typename: str) -> str:
    """ROS 2 type description hash (``RIHS01_<hex>``), as rosbag2 metadata records it."""
    if typename not in typestore().fielddefs:
        raise InputError(f"unknown message type {typename!r}")
    return typestore().hash_rihs01(typename)
