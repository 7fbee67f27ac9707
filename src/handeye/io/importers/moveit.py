"""Import MoveIt Calibration's saved samples (`moveit-samples` YAML) as a pose-only data set."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from handeye.choices import Setup
from handeye.data import Dataset
from handeye.errors import InvalidInputError, prefixed_errors
from handeye.geometry import Pose
from handeye.io.importers.common import import_meta, make_frame, resolve_setup, write_dataset
from handeye.targets import Target

MOVEIT_KIND = "moveit-samples"


def _sample_pose(value: Any, where: str) -> Pose:
    if not isinstance(value, list) or len(value) != 16:
        got = f"{len(value)} entries" if isinstance(value, list) else type(value).__name__
        msg = f"{where}: expected a row-major list of 16 numbers, got {got}"
        raise InvalidInputError(msg)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        msg = f"{where}: expected 16 numbers, got {value!r:.80}"
        raise InvalidInputError(msg)
    if not all(math.isfinite(float(v)) for v in value):
        msg = f"{where}: expected finite numbers, got {value!r:.80}"
        raise InvalidInputError(msg)
    rows = [[float(v) for v in value[4 * r : 4 * r + 4]] for r in range(4)]
    with prefixed_errors(where):
        return Pose.from_matrix(rows)


def parse_moveit_samples(data: Any, *, where: str = "samples") -> tuple[list[Pose], list[Pose]]:
    """Parse moveit_calibration's samples (the decoded YAML).

    Returns:
        (`base_T_flange` per sample, `camera_T_target` per sample).

    Raises:
        InvalidInputError: Naming the sample and key that is missing or malformed.
    """
    if not isinstance(data, list) or not data:
        got = "an empty list" if data == [] else type(data).__name__
        msg = f"{where}: expected a non-empty list of samples, got {got}"
        raise InvalidInputError(msg)
    robot: list[Pose] = []
    target: list[Pose] = []
    for i, sample in enumerate(data):
        here = f"{where}[{i}]"
        if not isinstance(sample, Mapping):
            msg = f"{here}: expected a mapping with effector_wrt_world and object_wrt_sensor"
            raise InvalidInputError(msg)
        for key in ("effector_wrt_world", "object_wrt_sensor"):
            if key not in sample:
                msg = f"{here}.{key}: missing (a sample holds effector_wrt_world and object_wrt_sensor)"
                raise InvalidInputError(msg)
        robot.append(_sample_pose(sample["effector_wrt_world"], f"{here}.effector_wrt_world"))
        target.append(_sample_pose(sample["object_wrt_sensor"], f"{here}.object_wrt_sensor"))
    return robot, target


def import_moveit_samples(
    source: Path | str,
    out_dir: Path | str,
    *,
    setup: Setup | str | None = None,
    target: Target | None = None,
) -> Dataset:
    """Import moveit_calibration's saved samples YAML as a pose-only data set in `out_dir`.

    Args:
        source: The samples .yaml file.
        out_dir: Folder to write `dataset.json` into (created if missing).
        setup: Eye-in-hand (default; the file does not say) or eye-to-hand.
        target: Optional target to record (pose-only frames do not need one).

    Raises:
        InvalidInputError: If the file is missing, not YAML, or a sample is malformed.
    """
    path = Path(source)
    if not path.is_file():
        msg = f"{MOVEIT_KIND}: {path} not found (expected moveit_calibration's samples .yaml)"
        raise InvalidInputError(msg)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        msg = f"{MOVEIT_KIND}: {path.name}: invalid YAML: {err}"
        raise InvalidInputError(" ".join(msg.split())) from None
    robot, tracked = parse_moveit_samples(data, where=path.name)
    frames = [
        make_frame(f"{path.name}[{i}]", base_T_flange=g, camera_T_target=c, name=f"sample{i:03d}")
        for i, (g, c) in enumerate(zip(robot, tracked, strict=True))
    ]
    chosen = resolve_setup(setup, Setup.EYE_IN_HAND, kind=MOVEIT_KIND, source_says=False)
    meta = import_meta(MOVEIT_KIND, path, [])
    return write_dataset(out_dir, setup=chosen, target=target, frames=frames, meta=meta)


__all__ = [
    "MOVEIT_KIND",
    "import_moveit_samples",
    "parse_moveit_samples",
]
