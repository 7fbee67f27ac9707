"""Which files: the formats at the core's edge, in millimetres and degrees where they use them.

- `options.py`: calibration options from CLI flags, Viam attributes and ROS parameters (and
  the `--prior NAME=VALUE+-STD` syntax), converted to SI in one place;
- `results.py`: the `handeye.result/1` document, its writer and its reader;
- `quality_json.py`: the quality blocks of that document;
- `viam.py`: Viam's JSON (poses in mm and orientation vectors), without the SDK;
- `importers/`: other tools' data sets into `handeye.dataset/1` folders;
- `exporters/`: a result for URDF, ROS, Viam and a kinematics YAML.
"""

from typing import TYPE_CHECKING

from handeye._lazy import lazy_attribute

if TYPE_CHECKING:
    from handeye.io.importers import (
        ImportFormat,
        import_dataset,
        import_industrial_calibration,
        import_npz,
        import_rwhe,
        import_tabb,
    )

_LAZY = {
    "ImportFormat": "handeye.io.importers",
    "import_dataset": "handeye.io.importers",
    "import_industrial_calibration": "handeye.io.importers",
    "import_npz": "handeye.io.importers",
    "import_rwhe": "handeye.io.importers",
    "import_tabb": "handeye.io.importers",
}
"""Imported on first use: reading a result (`handeye export`) needs none of the importers."""


def __getattr__(name: str) -> object:
    return lazy_attribute(__name__, _LAZY, name)


__all__ = [
    "ImportFormat",
    "import_dataset",
    "import_industrial_calibration",
    "import_npz",
    "import_rwhe",
    "import_tabb",
]
