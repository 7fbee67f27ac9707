"""Helpers shared by the importers: source files, image references, writing the data set."""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.data import Dataset, Frame, RobotStreamRef, save_dataset, stored_image_path
from handeye.errors import InvalidInputError, prefixed_errors
from handeye.files import atomic_copy_file
from handeye.geometry import Pose
from handeye.kinematics import RobotDescription
from handeye.targets import Target

logger = logging.getLogger(__name__)

IMAGES_DIR = "images"
"""Sub-folder of the output data set that `copy_images=True` copies images into."""


def source_file(source: Path | str, name: str, *, kind: str) -> Path:
    """Return `source/name` (or `source` itself when it is that file).

    Raises:
        InvalidInputError: If the file does not exist.
    """
    path = Path(source)
    if path.is_file():
        return path
    if not path.exists():
        msg = f"{kind}: source {path} not found (expected a folder holding {name})"
        raise InvalidInputError(msg)
    candidate = path / name
    if not candidate.is_file():
        msg = f"{kind}: {name} not found in {path} (expected the {kind} layout)"
        raise InvalidInputError(msg)
    return candidate


def read_text(path: Path, *, kind: str) -> str:
    """Read a UTF-8 (or Latin-1) text file, naming it in the error."""
    try:
        data = path.read_bytes()
    except OSError as err:
        msg = f"{kind}: cannot read {path}: {err.strerror}"
        raise InvalidInputError(msg) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def parse_floats(tokens: Iterable[str], *, where: str) -> list[float]:
    """Convert text tokens to floats, naming the first bad one."""
    out = []
    for token in tokens:
        try:
            out.append(float(token))
        except ValueError:
            msg = f"{where}: expected a number, got {token!r}"
            raise InvalidInputError(msg) from None
    return out


def make_frame(where: str, **fields: Any) -> Frame:
    """Build a frame, prefixing a validation error with `where` (file and line or index)."""
    with prefixed_errors(where):
        return Frame(**fields)


def image_reference(image: Path, out_dir: Path, *, copy_images: bool) -> str:
    """Return how the data set in `out_dir` refers to `image`, copying it if asked.

    Without copying, the data set's rule (`handeye.data.stored_image_path`): relative to
    `out_dir` when the image is inside it, else absolute, so that moving the data set folder
    does not break it. With copying, the file is copied byte for byte to `out_dir/images/`
    and referenced there (a self-contained data set).
    """
    if copy_images:
        atomic_copy_file(image, out_dir / IMAGES_DIR / image.name)
        return f"{IMAGES_DIR}/{image.name}"
    return stored_image_path(image, out_dir)


def image_frame(
    where: str, image: Path, *, base_T_flange: Pose, out_dir: Path, copy_images: bool
) -> Frame:
    """An image frame named after the image file's stem (`image_reference` says how it is stored).

    Raises:
        InvalidInputError: Prefixed with `where`, if the frame is not valid.
    """
    reference = image_reference(image, out_dir, copy_images=copy_images)
    return make_frame(where, base_T_flange=base_T_flange, image=reference, name=image.stem)


def check_unique_names(images: Iterable[Path], *, kind: str) -> None:
    """Refuse to copy two images with the same file name into one folder."""
    seen: dict[str, Path] = {}
    for image in images:
        if image.name in seen:
            msg = (
                f"{kind}: cannot copy {image} and {seen[image.name]} into {IMAGES_DIR}/: "
                f"expected distinct file names"
            )
            raise InvalidInputError(msg)
        seen[image.name] = image


def write_dataset(
    out_dir: Path | str,
    *,
    setup: Setup,
    target: Target | None,
    frames: list[Frame],
    camera: CameraModel | None = None,
    meta: Mapping[str, Any] | None = None,
    robot: RobotDescription | None = None,
    robot_stream: RobotStreamRef | None = None,
) -> Dataset:
    """Build the data set rooted at `out_dir`, save it atomically and return it."""
    out = Path(out_dir)
    if not frames:
        msg = "import: expected at least one frame, got none"
        raise InvalidInputError(msg)
    if (out / "dataset.json").exists():
        logger.warning("replacing the existing data set in %s", out)
    dataset = Dataset(
        setup=setup,
        target=target,
        camera=camera,
        frames=tuple(frames),
        root=out,
        meta=meta or {},
        robot=robot,
        robot_stream=robot_stream,
    )
    path = save_dataset(dataset, out)
    logger.info("wrote %d frames to %s", len(frames), path)
    return dataset


def resolve_setup(
    setup: Setup | str | None, default: Setup, *, kind: str, source_says: bool
) -> Setup:
    """Return the requested setup, or `default` (the source's, when `source_says`)."""
    if setup is None:
        return default
    chosen = Setup.parse(setup, where=f"{kind}: setup")
    if source_says and chosen is not default:
        logger.warning("%s: using setup %s instead of %s", kind, chosen.value, default.value)
    return chosen


def import_meta(kind: str, source: Path, warnings: list[str], **more: Any) -> dict[str, Any]:
    """Top-level `meta` of an imported data set: where it came from and what was noticed."""
    meta: dict[str, Any] = {"import": {"format": kind, "source": str(Path(source).resolve())}}
    if warnings:
        meta["import"]["warnings"] = list(warnings)
    meta.update(more)
    return meta


__all__ = [
    "IMAGES_DIR",
    "check_unique_names",
    "image_frame",
    "image_reference",
    "import_meta",
    "make_frame",
    "parse_floats",
    "read_text",
    "resolve_setup",
    "source_file",
    "write_dataset",
]
