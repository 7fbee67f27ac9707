"""Which files: the formats at the core's edge, in millimetres and degrees where they use them.

- `options.py`: calibration options from CLI flags, Viam attributes and ROS parameters (and
  the `--prior NAME=VALUE+-STD` syntax), converted to SI in one place;
- `results.py`: the `handeye.result/1` document, its writer and its reader;
- `quality_json.py`: the quality blocks of that document;
- `viam.py`: Viam's JSON (poses in mm and orientation vectors), without the SDK;
- `importers/`: other tools' data sets into `handeye.dataset/1` folders;
- `exporters/`: a result for URDF, ROS, Viam and a kinematics YAML.
"""

__all__: list[str] = []
