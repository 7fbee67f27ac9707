"""Importer for the arm-demos `calib_samples.npz` (pose pairs recorded from ROS tf).

Arrays: `arm_rotations` (N, 3, 3), `arm_translations` (N, 3, 1) or (N, 3), `tag_rotations`
(N, 3, 3), `tag_translations` (N, 3, 1) or (N, 3); metres. These are the inputs of
`cv2.calibrateHandEye` as the recorder passes them.

Conventions:
    `arm_*` is tf's base -> tool transform, i.e. `base_T_flange` (pose of the tool in the
    base); `tag_*` is tf's camera -> tag transform, `camera_T_target`. Frames are pose-only.
"""

from __future__ import annotations

import logging
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from handeye.choices import Setup
from handeye.data import Dataset
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.io.importers.common import import_meta, make_frame, resolve_setup, write_dataset
from handeye.targets import Target

logger = logging.getLogger(__name__)

KIND = "npz"
DEFAULT_FILE = "calib_samples.npz"
ARRAYS = ("arm_rotations", "arm_translations", "tag_rotations", "tag_translations")


def _load_arrays(path: Path) -> dict[str, np.ndarray[Any, Any]]:
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [name for name in ARRAYS if name not in data.files]
            if missing:
                msg = (
                    f"{path.name}: missing arrays {', '.join(missing)} (expected "
                    f"{', '.join(ARRAYS)}; found {', '.join(data.files) or 'none'})"
                )
                raise InvalidInputError(msg)
            return {name: np.asarray(data[name], dtype=np.float64) for name in ARRAYS}
    except InvalidInputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        msg = f"{path.name}: cannot read as a numpy .npz archive of numeric arrays: {err}"
        raise InvalidInputError(msg) from None


def _checked(arrays: dict[str, np.ndarray[Any, Any]], name: str) -> np.ndarray[Any, Any]:
    array = arrays[name]
    rotation = name.endswith("rotations")
    if rotation:
        ok = array.ndim == 3 and array.shape[1:] == (3, 3)
        expected = "(N, 3, 3)"
    else:
        ok = (array.ndim == 3 and array.shape[1:] == (3, 1)) or (
            array.ndim == 2 and array.shape[1] == 3
        )
        expected = "(N, 3, 1) or (N, 3)"
    if not ok or len(array) == 0:
        msg = f"{name}: expected shape {expected} with N >= 1, got {array.shape}"
        raise InvalidInputError(msg)
    return array if rotation else array.reshape(len(array), 3)


def import_npz(
    source: Path | str,
    out_dir: Path | str,
    *,
    setup: Setup | str | None = None,
    target: Target | None = None,
) -> Dataset:
    """Import an arm-demos `calib_samples.npz` as a pose-only data set in `out_dir`.

    Args:
        source: The .npz file, or a folder holding `calib_samples.npz`.
        out_dir: Folder to write `dataset.json` into (created if missing).
        setup: Eye-in-hand (default, as the recorder is written) or eye-to-hand.
        target: Optional target to record (pose-only frames do not need one).

    Returns:
        The written data set with one pose-only frame per sample.

    Raises:
        InvalidInputError: If an array is missing, has the wrong shape or counts disagree.
    """
    path = Path(source)
    if path.is_dir():
        path = path / DEFAULT_FILE
    if not path.is_file():
        msg = f"{KIND}: {path} not found (expected an .npz file or a folder holding {DEFAULT_FILE})"
        raise InvalidInputError(msg)
    arrays = _load_arrays(path)
    checked = {name: _checked(arrays, name) for name in ARRAYS}
    counts = {name: len(a) for name, a in checked.items()}
    if len(set(counts.values())) != 1:
        got = ", ".join(f"{name} {n}" for name, n in counts.items())
        msg = f"{path.name}: expected the same number of samples in every array, got {got}"
        raise InvalidInputError(msg)
    frames = []
    for i in range(counts[ARRAYS[0]]):
        where = f"{path.name} sample {i}"
        poses = []
        for prefix in ("arm", "tag"):
            try:
                poses.append(
                    Pose(checked[f"{prefix}_rotations"][i], checked[f"{prefix}_translations"][i])
                )
            except InvalidInputError as err:
                msg = f"{where}: {prefix}_rotations/{prefix}_translations: {err}"
                raise InvalidInputError(msg) from None
        frames.append(
            make_frame(where, base_T_flange=poses[0], camera_T_target=poses[1], name=f"sample{i}")
        )
    chosen = resolve_setup(setup, Setup.EYE_IN_HAND, kind=KIND, source_says=False)
    meta = import_meta(KIND, path, [])
    return write_dataset(out_dir, setup=chosen, target=target, frames=frames, meta=meta)


__all__ = ["import_npz"]
