"""Capture sessions: Robot/Camera protocols and the persisted, resumable capture loop.

```python
from handeye.session import run_session, resume_session

result = run_session(robot, camera, plan, target=board, setup="eye-in-hand",
                     folder="my-set", n_poses=15, max_attempts=45)
# interrupted? the folder is a valid data set; continue where it stopped:
result = resume_session("my-set", robot, camera, plan)
```
"""

from handeye.session.devices import (
    Camera,
    CaptureError,
    MotionPlanningError,
    PoseUnreachableError,
    Robot,
    RobotMotionError,
    SkipReason,
)
from handeye.session.loop import (
    SessionCallback,
    SessionProgress,
    SessionResult,
    load_session,
    resume_session,
    run_session,
)
from handeye.session.store import (
    SESSION_FILE,
    SESSION_FORMAT,
    Attempt,
    SessionState,
    SessionStatus,
)

__all__ = [
    "SESSION_FILE",
    "SESSION_FORMAT",
    "Attempt",
    "Camera",
    "CaptureError",
    "MotionPlanningError",
    "PoseUnreachableError",
    "Robot",
    "RobotMotionError",
    "SessionCallback",
    "SessionProgress",
    "SessionResult",
    "SessionState",
    "SessionStatus",
    "SkipReason",
    "load_session",
    "resume_session",
    "run_session",
]
