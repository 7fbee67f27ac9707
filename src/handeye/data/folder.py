"""A data set folder on disk: `dataset.json` with its images, loaded, saved and appended to.

Writes are atomic, and image paths are stored by one rule (`stored_image_path`), so that a
folder can be moved or copied without breaking it.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from handeye.data.codec import check_images, dataset_from_dict, dataset_to_dict
from handeye.data.dataset import Dataset, Frame
from handeye.errors import InputMistakeError, InvalidInputError

DATASET_FILE = "dataset.json"


def _dataset_file(path: Path | str) -> Path:
    p = Path(path)
    return p / DATASET_FILE if p.is_dir() or not p.suffix else p


def _reject_constant(name: str) -> Any:
    msg = f"{name} is not valid JSON (expected a finite number)"
    raise ValueError(msg)


def load_dataset(path: Path | str) -> Dataset:
    """Load and validate a data set from its folder or its `dataset.json`.

    Raises:
        InvalidInputError: If the file is missing, is not valid JSON (with line and column) or
            fails validation; the message starts with the file name.
    """
    file = _dataset_file(path)
    if not file.is_file():
        msg = (
            f"data set: no {file.name} at {file} (expected a data set folder or its {DATASET_FILE})"
        )
        raise InvalidInputError(msg)
    try:
        data = json.loads(file.read_text(encoding="utf-8"), parse_constant=_reject_constant)
    except json.JSONDecodeError as err:
        msg = f"{file}: invalid JSON at line {err.lineno}, column {err.colno}: {err.msg}"
        raise InvalidInputError(msg) from None
    except (UnicodeDecodeError, ValueError) as err:
        msg = f"{file}: invalid JSON: {err}"
        raise InvalidInputError(msg) from None
    try:
        return dataset_from_dict(data, root=file.parent)
    except InputMistakeError as err:
        raise err.prefixed(str(file)) from None
    except InvalidInputError as err:
        msg = f"{file}: {err}"
        raise InvalidInputError(msg) from None


def stored_image_path(image: Path | str, folder: Path | str) -> str:
    """Return how a data set in `folder` stores the path of `image` (an existing file).

    Inside `folder` (after resolving links and `..`), the path relative to it with `/`
    separators, so that the folder can be moved; anywhere else, the absolute path (as given
    when it is absolute), so that a moved or copied data set still finds it.
    """
    path = Path(image)
    resolved = path.resolve()
    try:
        return resolved.relative_to(Path(folder).resolve()).as_posix()
    except ValueError:
        return str(path if path.is_absolute() else resolved)


def _rerooted(dataset: Dataset, folder: Path) -> Dataset:
    """Rewrite image paths for a data set saved in `folder` when its root is another folder.

    Each image keeps pointing at the same file, stored by `stored_image_path`'s rule.
    """
    root = dataset.root
    if root is None or root.resolve() == folder.resolve():
        return dataset
    frames = []
    for frame in dataset.frames:
        if frame.image is not None:
            image = Path(frame.image)
            where = image if image.is_absolute() else root / image
            frame = dataclasses.replace(frame, image=stored_image_path(where, folder))
        frames.append(frame)
    stream = dataset.robot_stream
    if stream is not None and not Path(stream.file).is_absolute():
        stream = dataclasses.replace(stream, file=stored_image_path(root / stream.file, folder))
    return dataclasses.replace(dataset, frames=tuple(frames), robot_stream=stream)


def save_dataset(dataset: Dataset, folder: Path | str) -> Path:
    """Write `dataset.json` into `folder` atomically and return its path.

    When the data set's root is another folder, image paths are rewritten to name the same
    files from `folder`: relative when inside it, else absolute (`stored_image_path`). The file
    is written to a temporary file in `folder`, fsynced and renamed.

    Raises:
        InvalidInputError: If the data set has no frames, or an image file does not exist.
    """
    # Imported here: io sits above the core, and `_atomic` only needs the standard library.
    from handeye.files import atomic_write_json

    out = Path(folder)
    if not dataset.frames:
        msg = "frames: expected at least one frame to save, got none"
        raise InvalidInputError(msg)
    out.mkdir(parents=True, exist_ok=True)  # before checks: `../` needs existing folders
    saved = dataclasses.replace(_rerooted(dataset, out), root=out)
    check_images(saved)
    return atomic_write_json(out / DATASET_FILE, dataset_to_dict(saved))


def append_frame(folder: Path | str, frame: Frame) -> Dataset:
    """Add one frame to the data set in `folder`, rewriting `dataset.json` atomically.

    Returns:
        The data set with the new frame.

    Raises:
        InvalidInputError: If the folder holds no valid data set or the frame does not fit it.
    """
    dataset = load_dataset(folder)
    index = len(dataset.frames)
    try:
        grown = dataclasses.replace(dataset, frames=(*dataset.frames, frame))
    except InvalidInputError as err:
        msg = f"frame {index}: {err}" if not str(err).startswith("frame") else str(err)
        raise InvalidInputError(msg) from None
    save_dataset(grown, Path(folder))
    return grown


__all__ = [
    "DATASET_FILE",
    "append_frame",
    "load_dataset",
    "save_dataset",
    "stored_image_path",
]
