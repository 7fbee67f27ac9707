"""Importer for the RWHE-Calib (Ali et al. 2019) / KUKA layout.

Layout: `RobotPosesVec.txt` with one pose per line, 16 numbers (a row-major 4x4, metres;
commas or whitespace), and images `NN.png` (or `.bmp`, `.jpg`, `.jpeg`) in the same folder,
where NN is the line number, counted from 1 or from 0 (detected from the file names).

Conventions:
    Each line is `base_T_flange` (pose of the flange in the robot base), metres. The files do
    not say which board was used, so the target must be given.
"""

from __future__ import annotations

import logging
from pathlib import Path

from handeye.choices import Setup
from handeye.data import Dataset
from handeye.errors import InvalidInputError, prefixed_errors
from handeye.geometry import Pose
from handeye.io.importers import common
from handeye.targets import Target

logger = logging.getLogger(__name__)

KIND = "rwhe"
POSES_FILE = "RobotPosesVec.txt"
IMAGE_SUFFIXES = (".png", ".bmp", ".jpg", ".jpeg")


def read_poses_vec(path: Path) -> list[tuple[int, list[float]]]:
    """Read `RobotPosesVec.txt`: one row-major 4x4 (16 numbers) per non-empty line.

    Returns:
        (line number, 16 values) per pose, in file order.
    """
    rows = []
    for line_no, line in enumerate(common.read_text(path, kind=KIND).splitlines(), start=1):
        tokens = line.replace(",", " ").replace(";", " ").split()
        if not tokens:
            continue
        where = f"{path.name} line {line_no}"
        values = common.parse_floats(tokens, where=where)
        if len(values) != 16:
            msg = f"{where}: expected 16 numbers (a row-major 4x4), got {len(values)}"
            raise InvalidInputError(msg)
        rows.append((line_no, values))
    if not rows:
        msg = f"{path.name}: expected one 4x4 pose per line, got no poses"
        raise InvalidInputError(msg)
    return rows


def numbered_images(folder: Path) -> dict[int, Path]:
    """Map each image whose stem is a number (e.g. `07.png`) to that number."""
    found: dict[int, Path] = {}
    for path in sorted(folder.iterdir()):
        if not (path.is_file() and path.suffix.lower() in IMAGE_SUFFIXES and path.stem.isdigit()):
            continue
        number = int(path.stem)
        if number in found:
            msg = f"{KIND}: two images for number {number}: {found[number].name} and {path.name}"
            raise InvalidInputError(msg)
        found[number] = path
    return found


def detect_first_number(numbers: set[int], n_poses: int) -> int:
    """Return 0 or 1: how the image numbers count the pose lines.

    Raises:
        InvalidInputError: If the numbers fit neither counting.
    """
    if not numbers:
        msg = f"{KIND}: expected images named by pose number (e.g. 01.png), found none"
        raise InvalidInputError(msg)
    if 0 in numbers:
        first = 0
    elif max(numbers) == n_poses or 1 in numbers:
        first = 1
    else:
        msg = (
            f"{KIND}: cannot tell whether image numbers {sorted(numbers)[:5]}... count from 0 or 1"
        )
        raise InvalidInputError(msg)
    outside = sorted(n for n in numbers if not first <= n < first + n_poses)
    if outside:
        msg = (
            f"{KIND}: images numbered from {first} must be {first} .. {first + n_poses - 1} "
            f"for {n_poses} poses, got {outside[:5]}"
        )
        raise InvalidInputError(msg)
    return first


def import_rwhe(
    source: Path | str,
    out_dir: Path | str,
    *,
    target: Target,
    setup: Setup | str | None = None,
    copy_images: bool = False,
) -> Dataset:
    """Import an RWHE-Calib / KUKA folder into a data set in `out_dir`.

    Args:
        source: Folder holding `RobotPosesVec.txt` and the numbered images.
        out_dir: Folder to write `dataset.json` into (created if missing).
        target: The board in the images (the files do not say).
        setup: Eye-in-hand (default) or eye-to-hand.
        copy_images: Copy the images into `out_dir/images/` instead of referencing them.

    Returns:
        The written data set; poses without an image are skipped with a warning.

    Raises:
        InvalidInputError: If a file is missing or malformed, naming the file and line.
    """
    if not isinstance(target, Target):
        msg = f"{KIND}: target: expected a Target (the files do not name the board), got {target!r}"
        raise InvalidInputError(msg)
    poses_path = common.source_file(source, POSES_FILE, kind=KIND)
    folder = poses_path.parent
    rows = read_poses_vec(poses_path)
    images = numbered_images(folder)
    first = detect_first_number(set(images), len(rows))
    logger.info("%s: %d poses, %d images numbered from %d", KIND, len(rows), len(images), first)
    if copy_images:
        common.check_unique_names(images.values(), kind=KIND)
    warnings = []
    missing = [index + first for index in range(len(rows)) if index + first not in images]
    if missing:
        warnings.append(f"{len(missing)} poses have no image and were skipped: {missing[:10]}")
        logger.warning("%s: %s", KIND, warnings[-1])
    out = Path(out_dir)
    frames = []
    for index, (line_no, values) in enumerate(rows):
        image = images.get(index + first)
        if image is None:
            continue
        where = f"{POSES_FILE} line {line_no}"
        with prefixed_errors(where):
            base_T_flange = Pose.from_matrix([values[r * 4 : r * 4 + 4] for r in range(4)])
        frames.append(
            common.image_frame(
                where, image, base_T_flange=base_T_flange, out_dir=out, copy_images=copy_images
            )
        )
    chosen = common.resolve_setup(setup, Setup.EYE_IN_HAND, kind=KIND, source_says=False)
    meta = common.import_meta(KIND, folder, warnings, image_numbering_starts_at=first)
    return common.write_dataset(out, setup=chosen, target=target, frames=frames, meta=meta)


__all__ = ["detect_first_number", "import_rwhe", "numbered_images", "read_poses_vec"]
