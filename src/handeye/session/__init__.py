"""The capture engine: Robot/Camera/Observer protocols, plans, the resumable session folder.

```python
from handeye.session import ImageObserver, run_session, resume_session

result = run_session(robot, ImageObserver(camera, board), plan, setup="eye-in-hand",
                     folder="my-set", n_poses=15, max_attempts=45)
# interrupted? the folder is a valid data set; continue where it stopped:
result = resume_session("my-set", robot, ImageObserver(camera, board), plan)
```

Modules: `devices` (Robot, Camera, errors, skip reasons), `observers` (images or tracked
poses), `plan` (poses, joint targets, STAY), `goal` (the stopping rule's protocol), `state`
(`session.json`), `store` (the folder, written frame by frame), `engine` (run and resume),
`backend` (a cell the CLI re-creates).
"""

from handeye.session.backend import Backend, resume_capture, start_capture
from handeye.session.devices import (
    Camera,
    CaptureError,
    MotionPlanningError,
    PoseUnreachableError,
    Robot,
    RobotMotionError,
    RobotStateError,
    SkipReason,
)
from handeye.session.engine import (
    SessionCallback,
    SessionProgress,
    SessionResult,
    load_session,
    resume_session,
    run_session,
    tried_poses,
)
from handeye.session.goal import GoalCheck, StopRule
from handeye.session.observers import ImageObserver, Observation, Observer, PoseObserver, Tracker
from handeye.session.plan import STAY, JointTarget, PlanEntry, Stay, move_to
from handeye.session.state import (
    SESSION_FILE,
    SESSION_FORMAT,
    Attempt,
    CaptureSettings,
    SessionState,
    SessionStatus,
)
from handeye.session.store import SessionStore

__all__ = [
    "SESSION_FILE",
    "SESSION_FORMAT",
    "STAY",
    "Attempt",
    "Backend",
    "Camera",
    "CaptureError",
    "CaptureSettings",
    "GoalCheck",
    "ImageObserver",
    "JointTarget",
    "MotionPlanningError",
    "Observation",
    "Observer",
    "PlanEntry",
    "PoseObserver",
    "PoseUnreachableError",
    "Robot",
    "RobotMotionError",
    "RobotStateError",
    "SessionCallback",
    "SessionProgress",
    "SessionResult",
    "SessionState",
    "SessionStatus",
    "SessionStore",
    "SkipReason",
    "Stay",
    "StopRule",
    "Tracker",
    "load_session",
    "move_to",
    "resume_capture",
    "resume_session",
    "run_session",
    "start_capture",
    "tried_poses",
]
