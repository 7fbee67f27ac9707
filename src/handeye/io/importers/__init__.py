"""Importers of other tools' hand-eye data sets into the `handeye.dataset/1` format.

One function per file layout (each writes `OUT_DIR/dataset.json` and returns the data set):
`import_tabb`, `import_rwhe`, `import_npz`, `import_industrial_calibration` and
`import_moveit_samples` (moveit_calibration's samples YAML, in `io.export_ros`);
`import_dataset` dispatches on `ImportFormat`. Images are referenced where they are (relative
to the output folder when inside it, else by absolute path), or copied byte for byte into its
`images/` with `copy_images=True`; they are never altered.

ROS bags are not here: `handeye.ros.import_rosbag` reads them (the ROS layer sits above `io`
and uses its helpers), and `handeye import rosbag` calls it directly. `io` imports no module
of `ros`, `cli`, `viam`, `session` or `report` (tests/test_layers.py).
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path

from handeye.choices import Setup
from handeye.data import Dataset
from handeye.errors import InvalidInputError
from handeye.io.importers.industrial import import_industrial_calibration
from handeye.io.importers.moveit import import_moveit_samples
from handeye.io.importers.npz import import_npz
from handeye.io.importers.rwhe import import_rwhe
from handeye.io.importers.tabb import import_tabb
from handeye.targets import Target


class ImportFormat(str, Enum):
    """File layouts `import_dataset` understands (bags: `handeye.ros.import_rosbag`)."""

    TABB = "tabb"
    RWHE = "rwhe"
    NPZ = "npz"
    INDUSTRIAL_CALIBRATION = "industrial-calibration"
    MOVEIT_SAMPLES = "moveit-samples"


POSE_ONLY_FORMATS = frozenset({ImportFormat.NPZ, ImportFormat.MOVEIT_SAMPLES})
"""Layouts whose samples carry no images (so `copy_images` does not apply)."""


def _format(kind: ImportFormat | str) -> ImportFormat:
    try:
        return ImportFormat(kind)
    except ValueError:
        pass
    names = ", ".join(f.value for f in ImportFormat)
    msg = f"import format: expected one of {names}, got {kind!r}"
    if kind == "rosbag":
        msg += " (bags are read by handeye.ros.import_rosbag, in the ROS layer)"
    raise InvalidInputError(msg)


def import_dataset(
    kind: ImportFormat | str,
    source: Path | str,
    out_dir: Path | str,
    *,
    target: Target | None = None,
    setup: Setup | str | None = None,
    copy_images: bool = False,
    use_given_intrinsics: bool = False,
) -> Dataset:
    """Import `source` in layout `kind` into a data set in `out_dir`.

    Options a layout does not use are rejected rather than ignored.

    Raises:
        InvalidInputError: If `kind` is unknown, an option does not apply, or the source is
            missing or malformed.
    """
    fmt = _format(kind)
    if use_given_intrinsics and fmt is not ImportFormat.INDUSTRIAL_CALIBRATION:
        msg = f"{fmt.value}: use_given_intrinsics applies to industrial-calibration only"
        raise InvalidInputError(msg)
    if copy_images and fmt in POSE_ONLY_FORMATS:
        msg = f"{fmt.value}: copy_images does not apply (the samples are pose-only, no images)"
        raise InvalidInputError(msg)
    if fmt is ImportFormat.MOVEIT_SAMPLES:
        return import_moveit_samples(source, out_dir, setup=setup, target=target)
    if fmt is ImportFormat.NPZ:
        return import_npz(source, out_dir, setup=setup, target=target)
    if fmt is ImportFormat.TABB:
        return import_tabb(source, out_dir, copy_images=copy_images, target=target, setup=setup)
    if fmt is ImportFormat.RWHE:
        if target is None:
            msg = "rwhe: target: required (RobotPosesVec.txt does not name the board), got none"
            raise InvalidInputError(msg)
        return import_rwhe(source, out_dir, target=target, setup=setup, copy_images=copy_images)
    return import_industrial_calibration(
        source,
        out_dir,
        copy_images=copy_images,
        use_given_intrinsics=use_given_intrinsics,
        setup=setup,
        target=target,
    )


__all__ = [
    "POSE_ONLY_FORMATS",
    "ImportFormat",
    "import_dataset",
    "import_industrial_calibration",
    "import_moveit_samples",
    "import_npz",
    "import_rwhe",
    "import_tabb",
]
