"""File formats at the edges: importers of other tools' data sets (and atomic writes)."""

from handeye.io.importers import (
    ImportFormat,
    import_dataset,
    import_industrial_calibration,
    import_npz,
    import_rwhe,
    import_tabb,
)

__all__ = [
    "ImportFormat",
    "import_dataset",
    "import_industrial_calibration",
    "import_npz",
    "import_rwhe",
    "import_tabb",
]
