"""Atomic file writes: temporary file in the same folder, fsync, `os.replace`.

A reader (or a crash) sees either the old file or the new one, never a partial write. Only the
standard library is used, so the core's `dataset.save_dataset` can import this module lazily.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from handeye.errors import InvalidInputError

NEW_FILE_MODE = 0o644
"""Permissions of a newly created file (an existing file keeps its own)."""


def _fsync_dir(folder: Path) -> None:
    # Makes the rename itself durable on POSIX; directories cannot be opened on Windows.
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _atomic_write(path: Path, write: Any) -> Path:
    path = Path(path)
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    mode = path.stat().st_mode & 0o777 if path.exists() else NEW_FILE_MODE
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, mode)
        os.replace(tmp_name, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        raise
    _fsync_dir(folder)
    return path


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    """Write `data` to `path` atomically and return the path."""
    return _atomic_write(Path(path), lambda handle: handle.write(data))


def atomic_write_text(path: Path | str, text: str, *, encoding: str = "utf-8") -> Path:
    """Write `text` to `path` atomically and return the path."""
    return atomic_write_bytes(path, text.encode(encoding))


def atomic_copy_file(source: Path | str, destination: Path | str) -> Path:
    """Copy a file byte for byte to `destination` atomically and return the destination."""

    def copy(handle: Any) -> None:
        with open(source, "rb") as src:
            shutil.copyfileobj(src, handle)

    return _atomic_write(Path(destination), copy)


def dumps_json(document: Any) -> str:
    """Format JSON readably: objects indented, each list of numbers (a matrix row) on one line.

    Raises:
        InvalidInputError: If a float is not finite (JSON has no NaN or infinity).
    """
    return _dumps(document, 0) + "\n"


def atomic_write_json(path: Path | str, document: Any) -> Path:
    """Write a JSON document (formatted by `dumps_json`) atomically and return the path."""
    return atomic_write_text(path, dumps_json(document))


def _dumps(value: Any, level: int) -> str:
    pad, inner = "  " * level, "  " * (level + 1)
    if isinstance(value, Mapping):
        if not value:
            return "{}"
        items = [f"{inner}{json.dumps(str(k))}: {_dumps(v, level + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if hasattr(value, "tolist") and not isinstance(value, str | bytes):  # numpy values
        return _dumps(value.tolist(), level)
    if isinstance(value, Sequence) and not isinstance(value, str | bytes):
        if not value:
            return "[]"
        if all(isinstance(v, float | int | str) or v is None for v in value):
            try:
                return json.dumps(list(value), allow_nan=False, separators=(", ", ": "))
            except ValueError:
                bad = next(v for v in value if isinstance(v, float) and not math.isfinite(v))
                msg = f"JSON: expected finite numbers, got {bad}"
                raise InvalidInputError(msg) from None
        if all(not isinstance(v, Mapping | Sequence) or isinstance(v, str) for v in value):
            return "[" + ", ".join(_dumps(v, level + 1) for v in value) + "]"
        return "[\n" + ",\n".join(inner + _dumps(v, level + 1) for v in value) + "\n" + pad + "]"
    if isinstance(value, float) and not math.isfinite(value):
        msg = f"JSON: expected finite numbers, got {value}"
        raise InvalidInputError(msg)
    try:
        return json.dumps(value)
    except TypeError:
        msg = f"JSON: expected numbers, strings, lists or objects, got a {type(value).__name__}"
        raise InvalidInputError(msg) from None


__all__ = [
    "atomic_copy_file",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "dumps_json",
]
