"""A Viam arm with its pose tracker (or camera) as a capture backend (`handeye.session.Backend`).

The module's `run_calibration` (`handeye.viam.module.run`) builds one from its dependencies;
`handeye calibrate --viam` (`handeye.viam.client.backend.ViamBackend`) from a `RobotClient`.
Both capture with the configured plan and settings and record the same `session.json` meta
(`handeye.viam.module.config.session_meta`), so either continues the other's sessions.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics import RobotDescription
from handeye.planning import sampled_plan
from handeye.planning.adaptive import AdaptivePlan, PlanGoal
from handeye.session import CaptureSettings, Observer, PlanEntry
from handeye.targets import Target
from handeye.viam.devices import ViamRobot
from handeye.viam.module.hand_eye_config import SESSION_BACKEND, HandEyeConfig, session_meta

if TYPE_CHECKING:
    from handeye.calibration.result import Calibration


@dataclass(kw_only=True, eq=False)
class ViamCell:
    """The capture backend of a Viam machine.

    Attributes:
        config: The hand-eye attributes (seeded: the plan is the same on every call).
        robot: The arm.
        observer: The tracker's images, the poses of one tracked body, or a camera's images.
        source: A few words about the observer, for `describe`.
        attributes: What `session.json` records to re-create the cell (never an API key).
        address: The machine address (None: the module's own machine).
        source_meta: The image source, merged into the data set's `meta`.
    """

    name: ClassVar[str] = SESSION_BACKEND
    replays_plan: ClassVar[bool] = True

    config: HandEyeConfig
    robot: ViamRobot
    observer: Observer
    source: str
    attributes: Mapping[str, Any]
    address: str | None
    source_meta: Mapping[str, Any]

    @property
    def target(self) -> Target | None:
        """The calibration target (None: a pose tracker that reports poses only)."""
        return self.observer.target

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        return self.config.calibration_type

    @property
    def robot_description(self) -> RobotDescription | None:
        """The `robot_model` attribute's arm (Viam itself does not name the kinematic model)."""
        model = self.config.robot_model
        return None if model is None else RobotDescription(model=model)

    @property
    def settings(self) -> CaptureSettings:
        """Settling time and camera retries from the attributes."""
        return self.config.capture_settings

    def plan(self, *, max_attempts: int | None) -> Iterable[PlanEntry]:
        """The configured positions or the seeded sampler (the same on every call)."""
        return self.config.plan()

    @property
    def adaptive(self) -> bool:
        """Whether `pose_sampling.plan` is `adaptive` (`adaptive_plan`)."""
        sampling = self.config.pose_sampling
        return sampling is not None and sampling.plan == "adaptive"

    def adaptive_plan(
        self,
        goal: PlanGoal,
        latest: Callable[[], Calibration | None],
        *,
        max_poses: int | None,
        tried: Sequence[Pose] = (),
    ) -> AdaptivePlan:
        """Each next pose among the seeded sampler's draws, from the solve so far.

        Until the first solve the draws come in their order (no guess of the cell); a resumed
        session passes the poses it `tried`.
        """
        sampling = self.config.pose_sampling
        if sampling is None:
            msg = "adaptive plan: expected 'pose_sampling' (auto mode), got manual positions"
            raise InvalidInputError(msg)
        return AdaptivePlan(
            list(sampled_plan(sampling)),
            goal=goal,
            latest=latest,
            max_poses=max_poses,
            tried=tried,
        )

    @property
    def default_n_poses(self) -> int:
        """Frames wanted: every configured position, or `pose_sampling.n_poses`."""
        return self.config.n_poses

    @property
    def default_max_attempts(self) -> int:
        """Plan entries to try: every configured position, or `pose_sampling.max_attempts`."""
        return self.config.max_attempts

    def meta(self) -> dict[str, Any]:
        """The block stored in `session.json` (the attributes and the address)."""
        return session_meta(self.attributes, address=self.address)

    def dataset_meta(self) -> dict[str, Any]:
        """The image source, recorded in the data set."""
        return dict(self.source_meta)

    def describe(self) -> str:
        """One line about the machine (no secrets)."""
        config = self.config
        machine = f"Viam machine {self.address}" if self.address else "this Viam machine"
        motion = f", motion {config.motion}" if config.motion else ""
        target = self.target.describe() if self.target is not None else "tracked poses"
        return (
            f"{machine}: {self.setup.value}, arm {config.arm_name}{motion}, {self.source}, {target}"
        )

    def close(self) -> None:
        """Nothing to release (the caller owns the resources)."""


__all__ = ["ViamCell"]
