"""What comes in: data set values, priors, pose streams, the on-disk format and folder.

- `dataset.py`: `Frame`, `Dataset`, `RobotStreamRef` (values, validated on construction);
- `priors.py`: `ParameterPrior` on single mount or target-pose parameters;
- `streams.py`: `PoseStream`, a timestamped pose stream and its CSV;
- `codec.py`: the `handeye.dataset/1` document to and from a `Dataset`;
- `folder.py`: `load_dataset`, `save_dataset`, `append_frame` (a data set folder on disk).
"""

from handeye.data.codec import FORMAT_TAG, dataset_from_dict, dataset_to_dict
from handeye.data.dataset import MAX_TRANSLATION_M, Dataset, Frame, RobotStreamRef
from handeye.data.folder import (
    DATASET_FILE,
    append_frame,
    load_dataset,
    save_dataset,
    stored_image_path,
)
from handeye.data.priors import ParameterPrior

__all__ = [
    "DATASET_FILE",
    "FORMAT_TAG",
    "MAX_TRANSLATION_M",
    "Dataset",
    "Frame",
    "ParameterPrior",
    "RobotStreamRef",
    "append_frame",
    "dataset_from_dict",
    "dataset_to_dict",
    "load_dataset",
    "save_dataset",
    "stored_image_path",
]
