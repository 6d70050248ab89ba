"""Atomic writing of several files: all of them, or none."""

from __future__ import annotations

import os
from pathlib import Path

from gbnn_mission.errors import ExportError


def write_all(contents: dict[Path, str | bytes]) -> list[Path]:
    """Write every file: first each to a temporary sibling, then rename them all into place.
    If any temporary write fails, none of the files is created or changed.

    Raises :class:`ExportError` naming the file that could not be written.
    """
    tmps: list[tuple[Path, Path]] = []
    try:
        for path, data in contents.items():
            path = Path(path)
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            try:
                if isinstance(data, bytes):
                    tmp.write_bytes(data)
                else:
                    tmp.write_text(data, encoding="utf-8")
            except OSError as err:
                tmp.unlink(missing_ok=True)
                raise ExportError(f"{path}: cannot write ({err.strerror}); check the folder "
                                  "exists and is writable") from err
            tmps.append((tmp, path))
        for tmp, path in tmps:
            tmp.replace(path)
    finally:
        for tmp, _ in tmps:
            tmp.unlink(missing_ok=True)
    return [p for _, p in tmps]
