"""Find a bag's storage files on disk (MCAP ``.mcap`` or sqlite3 ``.db3``): a rosbag2
folder (``metadata.yaml`` listing its storage files; a recording split by size or duration
lists several, read in that order), a folder holding just one storage file (a recording
that never got its ``metadata.yaml``), the ``metadata.yaml`` itself, or a bare file. Which
storage a file is, the reader tells from its first bytes, not from its name or the
metadata. Every refusal is one ``InputError`` line naming the path."""

from __future__ import annotations

from pathlib import Path

import yaml

from tracked_ems.errors import InputError

# libyaml's safe loader when present: a rosbag2 metadata.yaml takes PyYAML's ~0.1 s.
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


STORAGES = ("mcap", "sqlite3")
SUFFIXES = ("*.mcap", "*.db3")


def is_bag(spec: str | Path) -> bool:
    """``spec`` names a bag (not a CSV): a folder with a metadata.yaml or a storage file, a .mcap or
    .db3 file, or a metadata.yaml."""
    path = Path(spec)
    if path.is_dir():
        return (path / "metadata.yaml").is_file() or any(any(path.glob(pattern)) for pattern in SUFFIXES)
    return path.suffix in (".mcap", ".db3") or path.name == "metadata.yaml"


def storage_files(path: Path) -> list[Path]:
    """The storage files of the bag at ``path``, in reading order."""
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    if path.is_file() and path.name == "metadata.yaml":
        path = path.parent
    if path.is_file():
        return [path]
    meta = path / "metadata.yaml"
    if meta.is_file():
        return storage_files_from_metadata(meta)
    found = sorted(f for pattern in SUFFIXES for f in path.glob(pattern))
    if len(found) == 1:
        return found
    if not found:
        raise InputError(f"{path}: not a bag (no metadata.yaml and no .mcap or .db3 file)")
    raise InputError(f"{path}: several storage files and no metadata.yaml to order them; pass one file")


def storage_files_from_metadata(meta: Path) -> list[Path]:
    """The storage files a rosbag2 ``metadata.yaml`` lists (MCAP or sqlite3, not compressed
    file by file or message by message, all present)."""
    try:
        info = yaml.load(meta.read_text(), Loader=_YAML_LOADER)["rosbag2_bagfile_information"]
        storage = str(info.get("storage_identifier", ""))
        files = [str(p) for p in info.get("relative_file_paths", [])]
        compression = str(info.get("compression_mode", "") or "")
    except (yaml.YAMLError, UnicodeDecodeError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"{meta}: not a rosbag2 metadata file ({type(exc).__name__})") from None
    if storage not in STORAGES:
        raise InputError(
            f"{meta}: storage {storage!r} is not supported, only MCAP and sqlite3 (ros2 bag convert can convert)"
        )
    if compression.lower() == "file":
        raise InputError(f"{meta}: file-compressed bags are not supported; decompress the storage files first")
    if compression.lower() == "message":
        raise InputError(f"{meta}: message-compressed bags are not supported (ros2 bag convert can convert)")
    if not files:
        raise InputError(f"{meta}: lists no storage files")
    missing = [f for f in files if not (meta.parent / f).is_file()]
    if missing:
        raise InputError(f"{meta}: lists {', '.join(missing)}, which {'is' if len(missing) == 1 else 'are'} missing")
    return [meta.parent / f for f in files]
