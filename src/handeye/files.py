"""Files the core writes: atomic writes, one JSON form, output paths checked before work.

Atomic writes go to a temporary file in the same folder, fsync, `os.replace`: a reader (or a
crash) sees either the old file or the new one, never a partial write.

`jsonable` is the one converter of results to plain JSON types (numpy values, tuples,
non-finite floats); `dumps_json` formats a document readably. `check_output_file` and
`check_output_folder` let a command refuse an unwritable output before it does any work, in one
line naming the flag or argument.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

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


def jsonable(value: Any) -> Any:
    """Convert a value to plain JSON types (what JSON and a protobuf Struct carry without loss).

    Mappings become dicts with string keys, tuples and arrays lists, numpy scalars Python
    numbers, and non-finite floats None (JSON has no inf or NaN).

    Raises:
        TypeError: For values that have no JSON form.
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, Path):
        return str(value)
    msg = f"JSON: {type(value).__name__} has no JSON form"
    raise TypeError(msg)


def _reason(err: OSError, folder: Path) -> str:
    if err.errno == errno.EROFS:
        return "read-only file system"
    if err.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if err.errno == errno.ENOENT and folder.is_dir():  # /proc, /sys: folders that take no files
        return f"{folder} does not accept new files"
    return (err.strerror or str(err)).lower()


def _existing_ancestor(path: Path) -> Path:
    folder = path
    while not folder.exists():
        if folder.parent == folder:
            break
        folder = folder.parent
    return folder


def _probe_folder(folder: Path, name: str, shown: Path) -> None:
    """Create and remove a file in `folder` (the only reliable writability test)."""
    if not folder.is_dir():
        msg = f"{name} {shown}: cannot write there ({folder} is not a folder)"
        raise InvalidInputError(msg)
    try:
        fd, probe = tempfile.mkstemp(prefix=".handeye-probe-", dir=folder)
    except OSError as err:
        msg = f"{name} {shown}: cannot write there ({_reason(err, folder)})"
        raise InvalidInputError(msg) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)


def check_output_file(path: Path | str, *, name: str) -> Path:
    """Check, before any work, that a file can be written at `path`.

    Args:
        path: The output file (its folders may not exist yet).
        name: How the user gave it (`--out`, `OUT`), named in the error.

    Returns:
        The path.

    Raises:
        InvalidInputError: One line, e.g. `--out /proc/x.json: cannot write there (read-only
            file system)`, if it is a folder or its nearest existing folder is not writable.
    """
    path = Path(path)
    if path.is_dir():
        msg = f"{name} {path}: cannot write there (it is a folder; give a file name)"
        raise InvalidInputError(msg)
    if path.exists() and not os.access(path, os.W_OK):
        msg = f"{name} {path}: cannot write there (permission denied)"
        raise InvalidInputError(msg)
    _probe_folder(_existing_ancestor(path.parent), name, path)
    return path


def check_output_folder(path: Path | str, *, name: str, must_be_new: bool = False) -> Path:
    """Check, before any work, that files can be written into the folder `path`.

    Args:
        path: The output folder (it may not exist yet).
        name: How the user gave it, named in the error.
        must_be_new: Refuse an existing non-empty folder (the caller names its `--force`).

    Returns:
        The path.

    Raises:
        InvalidInputError: If `path` is a file, is not empty while `must_be_new`, or cannot be
            written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        msg = f"{name} {path}: cannot write there (it is a file, expected a folder)"
        raise InvalidInputError(msg)
    if must_be_new and path.is_dir() and any(path.iterdir()):
        msg = f"{name} {path}: already exists and is not empty"
        raise InvalidInputError(msg)
    _probe_folder(_existing_ancestor(path), name, path)
    return path


__all__ = [
    "atomic_copy_file",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_output_file",
    "check_output_folder",
    "dumps_json",
    "jsonable",
]
