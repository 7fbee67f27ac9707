"""Importer for Tabb & Ahmad Yousef's robot-world hand-eye data sets (e.g. "Dataset 1").

Layout: `robot_cali.txt` (first token N, then N 4x4 matrices of 4 lines of 4 numbers each,
translation in millimetres), images `imageNN.png` / `image{k}.png` / `images/camera0/image{k}.png`
(pose k ↔ image k), and `calibration_object.txt` ("tile size: 28.5 mm" + "8x6 chessboard", or
Tabb's own `chess_mm_height/chess_mm_width/chess_height/chess_width` lines).

Conventions:
    Each matrix is Tabb's B_i, which maps base to hand coordinates: p_hand = B_i p_base, i.e.
    B_i = flange_T_base[i]. Hence `base_T_flange[i] = inv(B_i)`, with mm converted to metres.
    The camera rides on the hand: eye-in-hand. The chessboard has `chess_width` x
    `chess_height` inner corners, i.e. OpenCV's `patternSize = (cols, rows)`.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np

from handeye.choices import Setup
from handeye.data import Dataset
from handeye.errors import InvalidInputError, prefixed_errors
from handeye.geometry import Pose
from handeye.io.importers import common
from handeye.targets import Chessboard, Target
from handeye.units import MM_PER_M

logger = logging.getLogger(__name__)

KIND = "tabb"
POSES_FILE = "robot_cali.txt"
OBJECT_FILE = "calibration_object.txt"
_UNIT_PER_M = {"mm": MM_PER_M, "cm": 100.0, "m": 1.0}


def read_robot_cali(path: Path) -> list[np.ndarray]:
    """Read `robot_cali.txt`: the count, then that many row-major 4x4 matrices (B_i, mm).

    Raises:
        InvalidInputError: If the count is missing or the number of values does not match it.
    """
    tokens = common.read_text(path, kind=KIND).split()
    if not tokens:
        msg = f"{path.name}: empty file (expected a pose count and 4x4 matrices)"
        raise InvalidInputError(msg)
    try:
        count = int(tokens[0])
    except ValueError:
        msg = f"{path.name}: expected the number of poses as first token, got {tokens[0]!r}"
        raise InvalidInputError(msg) from None
    values = common.parse_floats(tokens[1:], where=path.name)
    if count <= 0 or len(values) != 16 * count:
        msg = (
            f"{path.name}: expected {count} 4x4 matrices ({16 * count} numbers) after the "
            f"count, got {len(values)} numbers"
        )
        raise InvalidInputError(msg)
    return list(np.asarray(values, dtype=np.float64).reshape(count, 4, 4))


def parse_calibration_object(text: str, *, where: str = OBJECT_FILE) -> Chessboard:
    """Parse a Tabb `calibration_object.txt` into a chessboard (square size in metres).

    Accepts "tile size: 28.5 mm" with "8x6 chessboard" (inner corners cols x rows), or the
    keyed form `chess_mm_height`, `chess_mm_width`, `chess_height` (rows), `chess_width` (cols).

    Raises:
        InvalidInputError: If the board size or square size cannot be found.
    """
    keyed: dict[str, str] = dict(re.findall(r"(?m)^\s*(chess_\w+)\s*[:=]?\s*([-+0-9.eE]+)", text))
    tile = re.search(r"(?i)tile\s*size\s*[:=]?\s*([0-9.]+)\s*(mm|cm|m)?\b", text)
    dims = re.search(r"(?i)\b(\d+)\s*[x×]\s*(\d+)\s*chess", text)
    try:
        if {"chess_width", "chess_height"} <= keyed.keys():
            cols, rows = int(float(keyed["chess_width"])), int(float(keyed["chess_height"]))
        elif dims:
            cols, rows = int(dims.group(1)), int(dims.group(2))
        else:
            msg = f"{where}: expected the board size ('8x6 chessboard' or chess_width/chess_height)"
            raise InvalidInputError(msg)
        if "chess_mm_width" in keyed:
            size_m = float(keyed["chess_mm_width"]) / MM_PER_M
            height_m = float(keyed.get("chess_mm_height", keyed["chess_mm_width"])) / MM_PER_M
            if abs(height_m - size_m) > 1e-12:
                msg = f"{where}: expected square tiles, got {size_m} m by {height_m} m"
                raise InvalidInputError(msg)
        elif tile:
            size_m = float(tile.group(1)) / _UNIT_PER_M[(tile.group(2) or "mm").lower()]
        else:
            msg = f"{where}: expected the square size ('tile size: 28.5 mm' or chess_mm_width)"
            raise InvalidInputError(msg)
    except InvalidInputError:
        raise
    except ValueError:
        msg = f"{where}: expected numbers for board and square size, got {text.strip()!r:.80}"
        raise InvalidInputError(msg) from None
    return Chessboard(inner_corners=(cols, rows), square_size_m=size_m)


def _image_for(source: Path, k: int) -> Path:
    names = [f"image{k:02d}.png", f"image{k}.png", f"images/camera0/image{k}.png"]
    for name in names:
        if (source / name).is_file():
            return source / name
    msg = f"{KIND}: no image for pose {k} in {source} (looked for {', '.join(names)})"
    raise InvalidInputError(msg)


def import_tabb(
    source: Path | str,
    out_dir: Path | str,
    *,
    copy_images: bool = False,
    target: Target | None = None,
    setup: Setup | str | None = None,
) -> Dataset:
    """Import a Tabb robot-world hand-eye data set folder into a data set in `out_dir`.

    Args:
        source: Folder holding `robot_cali.txt`, the images and `calibration_object.txt`.
        out_dir: Folder to write `dataset.json` into (created if missing).
        copy_images: Copy the images into `out_dir/images/` instead of referencing them.
        target: Board to use instead of `calibration_object.txt` (required if it is missing).
        setup: Override the setup (Tabb's data is eye-in-hand).

    Returns:
        The written data set (88 image frames for Dataset 1).

    Raises:
        InvalidInputError: If a file is missing or malformed, naming the file and the pose.
    """
    folder = Path(source)
    poses_path = common.source_file(folder, POSES_FILE, kind=KIND)
    folder = poses_path.parent
    if target is None:
        object_path = common.source_file(folder, OBJECT_FILE, kind=KIND)
        target = parse_calibration_object(common.read_text(object_path, kind=KIND))
    else:
        logger.info("%s: using the given target %r", KIND, target)
    matrices = read_robot_cali(poses_path)
    images = [_image_for(folder, k) for k in range(len(matrices))]
    if copy_images:
        common.check_unique_names(images, kind=KIND)
    out = Path(out_dir)
    frames = []
    for k, (b_mm, image) in enumerate(zip(matrices, images, strict=True)):
        where = f"{POSES_FILE} pose {k}"
        b_m = b_mm.copy()
        b_m[:3, 3] /= MM_PER_M
        with prefixed_errors(where):
            flange_T_base = Pose.from_matrix(b_m)
        frames.append(
            common.image_frame(
                where,
                image,
                base_T_flange=flange_T_base.inverse(),
                out_dir=out,
                copy_images=copy_images,
            )
        )
    meta = common.import_meta(KIND, folder, [])
    chosen = common.resolve_setup(setup, Setup.EYE_IN_HAND, kind=KIND, source_says=True)
    return common.write_dataset(out, setup=chosen, target=target, frames=frames, meta=meta)


__all__ = ["import_tabb", "parse_calibration_object", "read_robot_cali"]
