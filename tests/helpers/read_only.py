"""A folder made read-only as the kernel makes one for an unprivileged user, even as root.

`chmod 0o555` does not stop root (CI runs the suite as root), so a test that relies on it
must skip there. `read_only_folder` instead makes every call that would create, write or
rename something below the folder fail as the kernel fails it for a user without write
permission: `PermissionError` with errno EACCES. Reading is untouched.
"""

from __future__ import annotations

import builtins
import errno
import io
import os
from pathlib import Path
from typing import Any

import pytest

_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC


def read_only_folder(monkeypatch: pytest.MonkeyPatch, folder: Path) -> list[str]:
    """Refuse writes below `folder` with EACCES until the test ends.

    Returns:
        The paths whose writes were refused, in order (the test can assert some were tried).
    """
    root = Path(folder).resolve()
    refused: list[str] = []

    def inside(path: Any) -> bool:
        if isinstance(path, int):  # a file descriptor: already open
            return False
        target = Path(os.fsdecode(path)).resolve()
        return target == root or root in target.parents

    def deny(path: Any) -> None:
        refused.append(os.fsdecode(path))
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), os.fsdecode(path))

    real_open, real_mkdir = os.open, os.mkdir
    real_replace, real_rename = os.replace, os.rename
    real_io_open = io.open

    def os_open(path: Any, flags: int, *args: Any, **kwargs: Any) -> int:
        if flags & _WRITE_FLAGS and inside(path):
            deny(path)
        return real_open(path, flags, *args, **kwargs)

    def mkdir(path: Any, *args: Any, **kwargs: Any) -> None:
        if inside(path) and Path(os.fsdecode(path)).resolve() != root:
            deny(path)
        real_mkdir(path, *args, **kwargs)

    def replace(src: Any, dst: Any, *args: Any, **kwargs: Any) -> None:
        if inside(dst) or inside(src):
            deny(dst)
        real_replace(src, dst, *args, **kwargs)

    def rename(src: Any, dst: Any, *args: Any, **kwargs: Any) -> None:
        if inside(dst) or inside(src):
            deny(dst)
        real_rename(src, dst, *args, **kwargs)

    def file_open(file: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        if any(c in mode for c in "wax+") and inside(file):
            deny(file)
        return real_io_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(os, "open", os_open)
    monkeypatch.setattr(os, "mkdir", mkdir)
    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(os, "rename", rename)
    monkeypatch.setattr(io, "open", file_open)
    monkeypatch.setattr(builtins, "open", file_open)
    return refused


__all__ = ["read_only_folder"]
