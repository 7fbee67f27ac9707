"""Importers of other tools' hand-eye data sets into the `handeye.dataset/1` format.

One function per source layout (each writes `OUT_DIR/dataset.json` and returns the data set):
`import_tabb`, `import_rwhe`, `import_npz`, `import_industrial_calibration`,
`import_moveit_samples` (moveit_calibration's samples YAML, in `io.export_ros`) and
`handeye.ros.bag.import_rosbag` (ROS 1 / ROS 2 bags; imported only when used, as it sits in the
ROS layer and needs the `ros` extra); `import_dataset` dispatches on `ImportFormat`. Images are
referenced by a path relative to the output folder, or copied byte for byte with
`copy_images=True`; they are never altered (a bag's images are decoded and written as PNG).
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

from handeye.dataset import Dataset
from handeye.errors import InvalidInputError
from handeye.io.export_ros import import_moveit_samples
from handeye.io.import_industrial import import_industrial_calibration
from handeye.io.import_npz import import_npz
from handeye.io.import_rwhe import import_rwhe
from handeye.io.import_tabb import import_tabb
from handeye.setup import Setup
from handeye.targets import Target

if TYPE_CHECKING:
    from handeye.ros.bag import RosbagOptions


class ImportFormat(str, Enum):
    """Source layouts `handeye import` understands."""

    TABB = "tabb"
    RWHE = "rwhe"
    NPZ = "npz"
    INDUSTRIAL_CALIBRATION = "industrial-calibration"
    ROSBAG = "rosbag"
    MOVEIT_SAMPLES = "moveit-samples"


def import_dataset(
    kind: ImportFormat | str,
    source: Path | str,
    out_dir: Path | str,
    *,
    target: Target | None = None,
    setup: Setup | str | None = None,
    copy_images: bool = False,
    use_given_intrinsics: bool = False,
    rosbag: RosbagOptions | None = None,
) -> Dataset:
    """Import `source` in layout `kind` into a data set in `out_dir`.

    Options a layout does not use are rejected rather than ignored. `rosbag` (frames, topics,
    stillness criteria; `handeye.ros.bag.RosbagOptions`) is required for `ImportFormat.ROSBAG`.

    Raises:
        InvalidInputError: If `kind` is unknown, an option does not apply, or the source is
            missing or malformed.
    """
    try:
        fmt = ImportFormat(kind)
    except ValueError:
        names = ", ".join(f.value for f in ImportFormat)
        msg = f"import format: expected one of {names}, got {kind!r}"
        raise InvalidInputError(msg) from None
    if use_given_intrinsics and fmt is not ImportFormat.INDUSTRIAL_CALIBRATION:
        msg = f"{fmt.value}: use_given_intrinsics applies to industrial-calibration only"
        raise InvalidInputError(msg)
    if rosbag is not None and fmt is not ImportFormat.ROSBAG:
        msg = f"{fmt.value}: rosbag options apply to rosbag only"
        raise InvalidInputError(msg)
    if fmt in (ImportFormat.ROSBAG, ImportFormat.MOVEIT_SAMPLES) and copy_images:
        why = "bag images are always written as PNG" if fmt is ImportFormat.ROSBAG else "pose-only"
        msg = f"{fmt.value}: copy_images does not apply ({why})"
        raise InvalidInputError(msg)
    if fmt is ImportFormat.ROSBAG:
        if rosbag is None:
            msg = "rosbag: options: required (base and flange frames, image topic or tracker)"
            raise InvalidInputError(msg)
        from handeye.ros.bag import import_rosbag  # the ROS layer, imported only when used

        return import_rosbag(source, out_dir, options=rosbag, target=target, setup=setup)
    if fmt is ImportFormat.MOVEIT_SAMPLES:
        return import_moveit_samples(source, out_dir, setup=setup, target=target)
    if fmt is ImportFormat.TABB:
        return import_tabb(source, out_dir, copy_images=copy_images, target=target, setup=setup)
    if fmt is ImportFormat.RWHE:
        if target is None:
            msg = "rwhe: target: required (RobotPosesVec.txt does not name the board), got none"
            raise InvalidInputError(msg)
        return import_rwhe(source, out_dir, target=target, setup=setup, copy_images=copy_images)
    if fmt is ImportFormat.NPZ:
        if copy_images:
            msg = "npz: copy_images does not apply (the samples are pose-only, no images)"
            raise InvalidInputError(msg)
        return import_npz(source, out_dir, setup=setup, target=target)
    return import_industrial_calibration(
        source,
        out_dir,
        copy_images=copy_images,
        use_given_intrinsics=use_given_intrinsics,
        setup=setup,
        target=target,
    )


__all__ = [
    "ImportFormat",
    "import_dataset",
    "import_industrial_calibration",
    "import_moveit_samples",
    "import_npz",
    "import_rwhe",
    "import_tabb",
]
