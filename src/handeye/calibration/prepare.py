"""The one path every front end shares: frames -> detections -> intrinsics -> target poses.

`prepare_frames` turns robot poses plus images, pre-detected corners or tracker poses into
the per-frame inputs of the solvers: a camera model (given or calibrated from the same
images), `camera_T_target` per usable frame (planar PnP ambiguity and symmetric-board
numbering resolved against the other frames), and a status with a reason for every frame
that cannot be used. Nothing in here fails the whole run because of one bad frame.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handeye._types import FloatArray, Image
from handeye.camera import CameraModel
from handeye.camera.intrinsics import (
    MIN_VIEWS,
    IntrinsicsResult,
    calibrate_intrinsics,
    select_views,
)
from handeye.choices import FrameKind, Setup
from handeye.data import Dataset
from handeye.data.codec import unknown_key_warnings
from handeye.data.priors import ParameterPrior
from handeye.data.streams import DEFAULT_MAX_GAP_S, PoseStream, read_pose_stream
from handeye.errors import HandEyeError, InputMistakeError, InvalidInputError
from handeye.findings import Code, Finding, Level
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel
from handeye.kinematics.branches import (
    JointBranch,
    joints_from_poses_reason,
    matched_branches,
    session_branches,
)
from handeye.solvers import pnp_candidates, resolve_pnp, resolve_symmetric_flips
from handeye.solvers.motion import MotionClassification, classify_motion
from handeye.solvers.pnp import PnPCandidates
from handeye.solvers.time_offset import TimeOffset, estimate_time_offset
from handeye.targets import Charuco, Chessboard, Detection, Target
from handeye.targets.cache import cached_success, detect_images_cached
from handeye.targets.dictionary_probe import probe_charuco_layout, probe_dictionary
from handeye.targets.layout import probe_chessboard_layout

logger = logging.getLogger(__name__)

MIN_INTRINSICS_VIEWS = MIN_VIEWS
"""Fewest views with detections needed to calibrate intrinsics from the data set itself."""

Progress = Callable[[int, int], None]

MAX_FLIP_REJECTIONS = 2
"""A symmetric-board renumbering that would reject more frames than this (and a third of them)
is not applied: so many disagreeing frames point at the data, not at a few outliers."""


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameStatus:
    """What happened to one input frame.

    Attributes:
        index: Position of the frame in the input (data set order).
        used: True when the frame reached the solvers.
        reason: Why it was not used (or a note, e.g. renumbered), else None.
        kind: 'image', 'corners' or 'pose'.
        n_corners: Corners detected or given (0 for pose-only frames).
    """

    index: int
    used: bool
    reason: str | None = None
    kind: str = "image"
    n_corners: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class StreamAlignment:
    """Where the frames' robot poses come from when a robot stream is aligned to the camera.

    Attributes:
        stream: The robot's timestamped pose stream.
        times_s: Camera time of every data set frame (None where not recorded).
        max_gap_s: Longest stream gap interpolated across.
        offset: The camera-minus-robot clock offset the frames' `base_T_flange` are taken at
            (the stream at `time_s - offset`), with its std and the mount's sensitivity to it.
    """

    stream: PoseStream
    times_s: tuple[float | None, ...]
    max_gap_s: float
    offset: TimeOffset


@dataclass(frozen=True, slots=True, kw_only=True)
class PreparedFrames:
    """Solver inputs for the usable frames, plus the status of every input frame.

    Everything `handeye solve` applies to a data set is here, so that every fit of these
    frames (the solve, each cross-validation fold, each verification fold) fits the same
    problem: the data set's `priors`, the robot stream `alignment` at the estimated clock
    offset, and the `motion` class of the usable frames (computed once per set of frames).

    Sequences `indices`, `base_T_flange`, `camera_T_target`, `detections` and `pnp_rms_px`
    are parallel (one entry per usable frame); `detections[i]` is None for pose-only frames.
    `robot` is the arm's nominal model when the data set names one; `joints_rad` then holds
    the joint positions of every usable frame (None where not recorded), else it is empty.
    When the data set names a 6-joint arm but records no joints, `joint_branches` holds the
    joints of each configuration branch of the nominal inverse kinematics
    (`handeye.kinematics.branches`), `joints_rad` the first branch's, and the fit chooses the
    branch (`Fit.joint_branch`).
    """

    setup: Setup
    target: Target | None
    camera: CameraModel | None
    intrinsics: IntrinsicsResult | None
    indices: tuple[int, ...]
    base_T_flange: tuple[Pose, ...]
    camera_T_target: tuple[Pose, ...]
    detections: tuple[Detection | None, ...]
    pnp_rms_px: tuple[float | None, ...]
    status: tuple[FrameStatus, ...]
    image_paths: tuple[Path | None, ...] = ()
    warnings: tuple[str, ...] = ()
    robot: ArmModel | None = None
    joints_rad: tuple[tuple[float, ...] | None, ...] = ()
    joint_branches: tuple[JointBranch, ...] = ()
    priors: tuple[ParameterPrior, ...] = ()
    alignment: StreamAlignment | None = None
    motion: MotionClassification | None = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        motion = classify_motion(self.setup, self.base_T_flange) if self.n_used >= 2 else None
        object.__setattr__(self, "motion", motion)

    @property
    def n_used(self) -> int:
        """Number of frames that reach the solvers."""
        return len(self.indices)

    @property
    def joints_source(self) -> str | None:
        """Where `joints_rad` come from: "recorded", "inverse_kinematics" (None: no joints)."""
        if self.joint_branches:
            return "inverse_kinematics"
        return "recorded" if any(j is not None for j in self.joints_rad) else None

    @property
    def time_offset(self) -> TimeOffset | None:
        """The clock offset the robot poses are taken at (None: no stream aligned)."""
        return None if self.alignment is None else self.alignment.offset


ImageSource = str | Path | Image


def _camera_for_size(
    camera: CameraModel, size: tuple[int, int], warnings: list[str]
) -> CameraModel:
    if (camera.width, camera.height) == size:
        return camera
    warnings.append(
        f"camera intrinsics are for {camera.width}x{camera.height} but the images are "
        f"{size[0]}x{size[1]}; rescaled the intrinsics"
    )
    return camera.rescaled(*size)


def check_board_layout(target: Chessboard, images: Sequence[ImageSource]) -> None:
    """Fail at once when the first images show another chessboard layout than the given one.

    Every image data set is probed (`handeye.targets.layout`, about a quarter of a second): a
    board given one column short is also found in the images, as part of the real one, so a
    successful detection of the given layout does not settle it.

    Raises:
        InputMistakeError: With a `pattern_size` finding naming the layout found.
    """
    probe = probe_chessboard_layout(target, images)
    if not probe.mismatch or probe.found is None:
        return
    (cols, rows), (gc, gr) = probe.found, probe.given
    part = (
        " (only part of the board: its corners would be matched to the wrong squares)"
        if probe.n_given
        else ""
    )
    _refuse(
        Code.PATTERN_SIZE,
        f"found a {cols}x{rows} board in {probe.n_found} of {probe.n_probed} images checked; "
        f"the data set says {gc}x{gr}{part}",
        fix=(
            f"set the target's inner_corners to [{cols}, {rows}] (inner corners: one less than "
            "the squares along each side)"
        ),
    )


def check_charuco_board(target: Charuco, images: Sequence[ImageSource]) -> None:
    """Fail when the images a ChArUco board was not found in show another board.

    First the marker family (`target_dictionary`), then the layout: the squares the other way
    round or the other square colouring (`pattern_size`).

    Raises:
        InputMistakeError: With the finding naming the field to change and its value.
    """
    probe = probe_dictionary(target, images)
    if probe.mismatch and probe.found is not None:
        _refuse(
            Code.TARGET_DICTIONARY,
            f"the ChArUco board was not found in most images: {probe.n_found} of "
            f"{probe.n_probed} checked show markers of {probe.found}'s family, the data set "
            f"says {probe.given}",
            fix=f"set the target's dictionary to {probe.found} (the one the board was printed with)",
        )
    layout = probe_charuco_layout(target, images)
    if not layout.mismatch or layout.found is None:
        return
    found = layout.found
    changes = []
    if found.squares != target.squares:
        changes.append(f"squares to [{found.cols}, {found.rows}]")
    if found.legacy_pattern != target.legacy_pattern:
        changes.append(f"legacy_pattern to {str(found.legacy_pattern).lower()}")
    _refuse(
        Code.PATTERN_SIZE,
        f"the ChArUco board was not found in most images: {layout.n_found} of "
        f"{layout.n_probed} checked show it as {found.describe()} (the data set says "
        f"{target.describe()}: its markers decode but no corner lies between them)",
        fix=f"set the target's {' and '.join(changes)}",
    )


def _refuse(code: Code, message: str, *, fix: str) -> None:
    """Raise the FAIL finding of a check made before detecting every image (fix in the text)."""
    finding = Finding(code=code, level=Level.FAIL, message=message, fix=fix)
    msg = f"{message}; fix: {fix}"
    raise InputMistakeError(msg, findings=(finding,))


@dataclass(frozen=True, slots=True, kw_only=True)
class _Found:
    """What the stages have found so far, by input frame index (each stage returns a new one)."""

    detections: Mapping[int, Detection]
    reasons: Mapping[int, str]
    sizes: Mapping[int, tuple[int, int]]
    warnings: tuple[str, ...] = ()
    candidates: Mapping[int, PnPCandidates] = dataclasses.field(default_factory=dict)

    def dropping(self, rejected: Mapping[int, str], *, warnings: Sequence[str] = ()) -> _Found:
        """Without the frames in `rejected` (their reasons recorded), plus `warnings`."""
        return _Found(
            detections={i: d for i, d in self.detections.items() if i not in rejected},
            reasons={**self.reasons, **rejected},
            sizes=self.sizes,
            warnings=(*self.warnings, *warnings),
            candidates={i: c for i, c in self.candidates.items() if i not in rejected},
        )


_KIND = {"images": "image", "corners": "corners", "poses": "pose"}


def _frame_kinds(
    n: int, given: Mapping[str, Sequence[Any] | None]
) -> tuple[list[str], dict[str, Sequence[Any]]]:
    """Each frame's one source ('image', 'corners' or 'pose') and the source sequences."""
    sources: dict[str, Sequence[Any]] = {}
    for name, seq in given.items():
        if seq is not None:
            if len(seq) != n:
                msg = f"{name}: expected {n} entries (one per robot pose), got {len(seq)}"
                raise InvalidInputError(msg)
            sources[name] = seq
    kinds: list[str] = []
    for i in range(n):
        present = [k for k, seq in sources.items() if seq[i] is not None]
        if len(present) != 1:
            msg = (
                f"frame {i}: expected exactly one of image, corners, pose, got {present or 'none'}"
            )
            raise InvalidInputError(msg)
        kinds.append(_KIND[present[0]])
    return kinds, sources


def _detected(
    target: Target | None,
    kinds: Sequence[str],
    sources: Mapping[str, Sequence[Any]],
    *,
    workers: int,
    progress: Progress | None,
    cache_folder: Path | None,
) -> _Found:
    """Detections of the image frames (the board layout checked first) and the given corners.

    With a `cache_folder` (the data set folder) the detections come from its cache where it
    has them (`handeye.targets.cache`); a cached detection of the first image means the
    layout is right, and the layout probe is skipped.
    """
    reasons: dict[int, str] = {}
    detections: dict[int, Detection] = {}
    sizes: dict[int, tuple[int, int]] = {}
    image_indices = [i for i, k in enumerate(kinds) if k == "image"]
    images = [sources["images"][i] for i in image_indices]
    if (
        images
        and isinstance(target, Chessboard)
        and not cached_success(target, images[0], cache_folder=cache_folder)
    ):
        check_board_layout(target, images)
    if image_indices and target is not None:
        outcomes = detect_images_cached(
            target, images, cache_folder=cache_folder, workers=workers, progress=progress
        )
        for i, outcome in zip(image_indices, outcomes, strict=True):
            if outcome.detection is None:
                reasons[i] = outcome.reason or "target not found"
            else:
                detections[i] = outcome.detection
            if outcome.image_size is not None:
                sizes[i] = outcome.image_size
        if isinstance(target, Charuco) and 2 * len(reasons) > len(image_indices):
            failed = [sources["images"][i] for i in image_indices if i in reasons]
            check_charuco_board(target, failed)
    for i, k in enumerate(kinds):
        if k == "corners":
            detections[i] = sources["corners"][i]
    return _Found(detections=detections, reasons=reasons, sizes=sizes)


def _with_camera(
    target: Target | None, camera: CameraModel | None, found: _Found
) -> tuple[CameraModel | None, IntrinsicsResult | None, _Found]:
    """The camera model: given (rescaled to the images) or calibrated from the detections."""
    if target is None or not found.detections:
        return camera, None, found
    selection = select_views(found.detections, found.sizes, min_corners=target.min_corners)
    found = found.dropping(selection.rejected)
    size = selection.image_size
    if not found.detections:
        return camera, None, found
    if camera is not None:
        warnings: list[str] = []
        if size is not None:
            camera = _camera_for_size(camera, size, warnings)
        return camera, None, found.dropping({}, warnings=warnings)
    if size is None:
        msg = (
            "camera: missing; pre-detected corners without images need the data set's "
            "`camera` intrinsics"
        )
        raise InvalidInputError(msg)
    if len(found.detections) < MIN_INTRINSICS_VIEWS:
        msg = (
            f"camera: cannot calibrate intrinsics from {len(found.detections)} usable views; "
            f"expected >= {MIN_INTRINSICS_VIEWS} (or give `camera` in the data set)"
        )
        raise InvalidInputError(msg)
    intrinsics = calibrate_intrinsics(list(found.detections.values()), size)
    logger.info(
        "calibrated intrinsics from %d views: RMS %.3f px",
        len(found.detections),
        intrinsics.rms_px,
    )
    return intrinsics.camera, intrinsics, found


def _renumbered(
    setup: Setup,
    base_T_flange: Sequence[Pose],
    camera: CameraModel | None,
    target: Target | None,
    found: _Found,
) -> _Found:
    """Symmetric chessboards: one numbering for every frame (flipped frames renumbered)."""
    if camera is None or not isinstance(target, Chessboard) or not target.symmetric:
        return found
    order = sorted(found.detections)
    if not order:
        return found
    try:
        flips = resolve_symmetric_flips(
            setup,
            [base_T_flange[i] for i in order],
            camera,
            [found.detections[i] for i in order],
            target=target,
        )
    except HandEyeError as err:
        return found.dropping(
            {}, warnings=[f"could not check the symmetric board numbering: {err}"]
        )
    if len(flips.rejected) > max(MAX_FLIP_REJECTIONS, len(order) // 3):
        # Far more frames than a few outliers disagree with every numbering: the robot poses and
        # the images do not fit together at all (the doctor looks for why). Keep the detections.
        return found.dropping(
            {},
            warnings=[
                f"could not number the symmetric board consistently: {len(flips.rejected)} of "
                f"{len(order)} frames fit no numbering through the robot poses"
            ],
        )
    renumbered = dict(found.detections)
    for local, det in enumerate(flips.detections):
        renumbered[order[local]] = det
    notes = [
        f"frame {order[local]}: board numbered from the opposite corner; renumbered"
        for local in flips.flipped_indices
    ]
    rejected = {order[r.index]: r.reason for r in flips.rejected}
    candidates = {order[local]: c for local, c in enumerate(flips.candidates)}
    return dataclasses.replace(found, detections=renumbered, candidates=candidates).dropping(
        rejected, warnings=notes
    )


def _target_poses(
    setup: Setup, base_T_flange: Sequence[Pose], camera: CameraModel | None, found: _Found
) -> tuple[dict[int, Pose], dict[int, float | None], _Found]:
    """`camera_T_target` of every detected frame, the planar PnP ambiguity resolved."""
    if camera is None:
        return {}, {}, found
    candidates: dict[int, PnPCandidates] = {}
    failed: dict[int, str] = {}
    for i in sorted(found.detections):
        known = found.candidates.get(i)  # computed while resolving a symmetric board
        if known is not None:
            candidates[i] = known
            continue
        try:
            candidates[i] = pnp_candidates(camera, found.detections[i])
        except HandEyeError as err:
            failed[i] = f"pose estimation failed: {err}"
    found = found.dropping(failed)
    if not candidates:
        return {}, {}, found
    order = sorted(candidates)
    try:
        resolution = resolve_pnp(
            setup, [base_T_flange[i] for i in order], [candidates[i] for i in order]
        )
        chosen, branches = resolution.camera_T_target, resolution.branch
    except HandEyeError as err:
        found = found.dropping(
            {}, warnings=[f"planar PnP ambiguity not resolved across frames: {err}"]
        )
        chosen = tuple(candidates[i].best for i in order)
        branches = tuple(0 for _ in order)
    poses = {i: chosen[k] for k, i in enumerate(order)}
    rms: dict[int, float | None] = {
        i: float(candidates[i].rms_px[branches[k]]) for k, i in enumerate(order)
    }
    return poses, rms, found


def prepare_frames(
    *,
    setup: Setup | str,
    target: Target | None,
    camera: CameraModel | None,
    base_T_flange: Sequence[Pose],
    images: Sequence[ImageSource | None] | None = None,
    corners: Sequence[Detection | None] | None = None,
    poses: Sequence[Pose | None] | None = None,
    image_paths: Sequence[Path | None] | None = None,
    workers: int = 2,
    progress: Progress | None = None,
    cache_folder: Path | None = None,
    robot: ArmModel | None = None,
    joints_rad: Sequence[Sequence[float] | None] | None = None,
) -> PreparedFrames:
    """Detect, calibrate intrinsics if needed, and estimate `camera_T_target` per frame.

    Each frame has exactly one source: `images[i]` (path or array), `corners[i]` or
    `poses[i]` (a tracker's `camera_T_target`). Stages: frame kinds -> detection (board layout
    checked first; from the detection cache of `cache_folder` where it has them) -> camera
    model -> symmetric-board numbering -> PnP with the planar ambiguity resolved across frames.
    `robot` and `joints_rad` (one entry per frame, None where not recorded) pass through to
    the solvers for kinematic calibration.

    Raises:
        InputMistakeError: If the images show another chessboard layout than the target's.
        InvalidInputError: If the inputs disagree in length, a frame has no source, the
            camera cannot be calibrated (fewer than 3 usable views) or is needed but unknown.
    """
    setup = Setup.parse(setup)
    if joints_rad is not None and len(joints_rad) != len(base_T_flange):
        msg = (
            f"joints_rad: expected one entry per frame ({len(base_T_flange)}), "
            f"got {len(joints_rad)}"
        )
        raise InvalidInputError(msg)
    kinds, sources = _frame_kinds(
        len(base_T_flange), {"images": images, "corners": corners, "poses": poses}
    )
    if target is None and any(k != "pose" for k in kinds):
        msg = "target: missing; frames with images or corners need a target"
        raise InvalidInputError(msg)
    found = _detected(
        target, kinds, sources, workers=workers, progress=progress, cache_folder=cache_folder
    )
    camera, intrinsics, found = _with_camera(target, camera, found)
    found = _renumbered(setup, base_T_flange, camera, target, found)
    camera_T_target, pnp_rms, found = _target_poses(setup, base_T_flange, camera, found)
    for i, k in enumerate(kinds):
        if k == "pose":
            camera_T_target[i] = sources["poses"][i]
            pnp_rms[i] = None
    used = sorted(camera_T_target)
    status = tuple(
        FrameStatus(
            index=i,
            used=i in camera_T_target,
            reason=found.reasons.get(i),
            kind=k,
            n_corners=len(d) if (d := found.detections.get(i)) is not None else 0,
        )
        for i, k in enumerate(kinds)
    )
    prepared = PreparedFrames(
        setup=setup,
        target=target,
        camera=camera,
        intrinsics=intrinsics,
        indices=tuple(used),
        base_T_flange=tuple(base_T_flange[i] for i in used),
        camera_T_target=tuple(camera_T_target[i] for i in used),
        detections=tuple(found.detections.get(i) for i in used),
        pnp_rms_px=tuple(pnp_rms[i] for i in used),
        status=status,
        image_paths=tuple(image_paths[i] if image_paths is not None else None for i in used),
        warnings=found.warnings,
        robot=robot,
        joints_rad=_used_joints(robot, joints_rad, used),
    )
    return with_ik_joints(prepared)


def with_ik_joints(prepared: PreparedFrames) -> PreparedFrames:
    """The frames with joints from the nominal inverse kinematics, where none are recorded.

    Only for a named arm with no recorded joints (`PreparedFrames.joint_branches`); frames
    that already carry IK joints get them again for their (possibly moved) poses.
    """
    robot = prepared.robot
    recorded = any(j is not None for j in prepared.joints_rad) and not prepared.joint_branches
    if robot is None or recorded or prepared.n_used == 0:
        return prepared
    reason = joints_from_poses_reason(robot)
    branches = () if reason is not None else session_branches(robot, prepared.base_T_flange)
    if not branches:
        why = reason or (
            f"no configuration branch of the nominal {robot.name} reaches every frame within "
            "its joint limits"
        )
        line = f"robot: joints_rad not recorded and not recovered: {why}; the poses are solved as given"
        return dataclasses.replace(
            prepared, joints_rad=(), joint_branches=(), warnings=(*prepared.warnings, line)
        )
    logger.info(
        "%s: joints from the nominal inverse kinematics, %d configuration branch(es)",
        robot.name,
        len(branches),
    )
    if prepared.joint_branches:  # poses moved: keep each branch where it was (a fit's index)
        branches = matched_branches(prepared.joint_branches, branches)
    return dataclasses.replace(prepared, joints_rad=branches[0].joints_rad, joint_branches=branches)


def _used_joints(
    robot: ArmModel | None, joints_rad: Sequence[Sequence[float] | None] | None, used: list[int]
) -> tuple[tuple[float, ...] | None, ...]:
    if robot is None or joints_rad is None:
        return ()
    return tuple(None if (j := joints_rad[i]) is None else tuple(float(v) for v in j) for i in used)


def prepare_dataset(
    dataset: Dataset, *, workers: int = 2, progress: Progress | None = None
) -> PreparedFrames:
    """Everything `handeye solve` applies to a data set, prepared once (the one door).

    `prepare_frames` on the data set's frames (image paths resolved against its folder), with
    the data set's priors attached and, when its `robot_stream` asks for it, the clock offset
    estimated and the robot poses taken from the stream at that offset (`align_to_stream`).

    The data set's folder keeps the detection cache (`.handeye/detections.json`), so a second
    solve, a report or an evaluation of the same images detects nothing again.

    Raises:
        InvalidInputError: Unusable input, a malformed stream file, or a used frame without
            `time_s` when the offset is to be estimated.
    """
    images: list[ImageSource | None] = []
    corners: list[Detection | None] = []
    poses: list[Pose | None] = []
    paths: list[Path | None] = []
    for index, frame in enumerate(dataset.frames):
        is_image = frame.kind is FrameKind.IMAGE
        path = dataset.image_path(index) if is_image else None
        images.append(path)
        paths.append(path)
        corners.append(frame.corners)
        poses.append(frame.camera_T_target)
    prepared = prepare_frames(
        setup=dataset.setup,
        target=dataset.target,
        camera=dataset.camera,
        base_T_flange=[f.base_T_flange for f in dataset.frames],
        images=images if any(p is not None for p in images) else None,
        corners=corners if any(c is not None for c in corners) else None,
        poses=poses if any(p is not None for p in poses) else None,
        image_paths=paths,
        workers=workers,
        progress=progress,
        cache_folder=dataset.root,
        robot=dataset.robot.arm() if dataset.robot is not None else None,
        joints_rad=[f.joints_rad for f in dataset.frames],
    )
    unknown = unknown_key_warnings(dataset)  # shown with the result, not only with -v
    for line in unknown:
        logger.warning("%s", line)
    prepared = dataclasses.replace(
        prepared, priors=dataset.priors, warnings=(*unknown, *prepared.warnings)
    )
    return _with_stream(dataset, prepared)


def subset(prepared: PreparedFrames, keep: Sequence[int]) -> PreparedFrames:
    """Return the prepared frames restricted to positions `keep` (0-based among used frames)."""
    keep = list(keep)
    idx = np.asarray(keep, dtype=int)
    if idx.size and (idx.min() < 0 or idx.max() >= prepared.n_used):
        msg = f"keep: expected positions in 0..{prepared.n_used - 1}, got {keep}"
        raise InvalidInputError(msg)

    def pick(seq: Sequence[Any]) -> tuple[Any, ...]:
        return tuple(seq[i] for i in keep)

    return PreparedFrames(
        setup=prepared.setup,
        target=prepared.target,
        camera=prepared.camera,
        intrinsics=prepared.intrinsics,
        indices=pick(prepared.indices),
        base_T_flange=pick(prepared.base_T_flange),
        camera_T_target=pick(prepared.camera_T_target),
        detections=pick(prepared.detections),
        pnp_rms_px=pick(prepared.pnp_rms_px),
        status=prepared.status,
        image_paths=pick(prepared.image_paths) if prepared.image_paths else (),
        warnings=prepared.warnings,
        robot=prepared.robot,
        joints_rad=pick(prepared.joints_rad) if prepared.joints_rad else (),
        joint_branches=tuple(
            dataclasses.replace(
                b,
                joints_rad=pick(b.joints_rad),
                jumps=tuple(keep.index(k) for k in b.jumps if k in keep),
            )
            for b in prepared.joint_branches
        ),
        priors=prepared.priors,
        alignment=prepared.alignment,
    )


def frame_times(prepared: PreparedFrames, times_s: Sequence[float | None]) -> FloatArray:
    """The camera time of each used frame (`times_s` per data set frame).

    Raises:
        InvalidInputError: If a used frame has no time.
    """
    out = []
    for index in prepared.indices:
        time_s = times_s[index]
        if time_s is None:
            msg = f"frame {index}: time_s: expected the camera time (to estimate the time offset)"
            raise InvalidInputError(msg)
        out.append(time_s)
    return np.asarray(out, dtype=np.float64)


def shifted(
    prepared: PreparedFrames,
    stream: PoseStream,
    times_s: FloatArray,
    offset_s: float,
    *,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> PreparedFrames:
    """The prepared frames with `base_T_flange` from the stream at `times_s - offset_s`.

    Frames whose shifted time falls outside the stream (or in a gap) are no longer used.
    """
    rot, trans, valid = stream.at(times_s - offset_s, max_gap_s=max_gap_s)
    poses = tuple(
        Pose(rot[i], trans[i]) if valid[i] else prepared.base_T_flange[i] for i in range(len(rot))
    )
    dropped = {prepared.indices[i] for i in np.flatnonzero(~valid)}
    reason = f"outside the robot stream at the time offset {offset_s:+.4f} s"
    status = tuple(
        dataclasses.replace(s, used=False, reason=reason) if s.index in dropped else s
        for s in prepared.status
    )
    moved = dataclasses.replace(prepared, base_T_flange=poses, status=status)
    kept = subset(moved, [int(i) for i in np.flatnonzero(valid)])
    return with_ik_joints(kept) if kept.joint_branches else kept


def _with_stream(dataset: Dataset, prepared: PreparedFrames) -> PreparedFrames:
    """The frames aligned to the data set's robot stream when it asks for an offset estimate.

    A data set whose `robot_stream` file is missing still solves, at the stored robot poses
    (the stream interpolated at the camera times, i.e. offset 0), with a warning that says so.
    """
    ref, path = dataset.robot_stream, dataset.robot_stream_path()
    if ref is None or not ref.estimate_time_offset or path is None:
        return prepared
    if not path.is_file():
        warning = (
            f"robot_stream: {path} not found, so the time offset was not estimated (the frames "
            "keep the robot poses stored at their camera times)"
        )
        logger.warning("%s", warning)
        return dataclasses.replace(prepared, warnings=(*prepared.warnings, warning))
    times = tuple(f.time_s for f in dataset.frames)
    return align_to_stream(prepared, read_pose_stream(path), times, max_gap_s=ref.max_gap_s)


def align_to_stream(
    prepared: PreparedFrames,
    stream: PoseStream,
    times_s: Sequence[float | None],
    *,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> PreparedFrames:
    """Estimate the clock offset from these frames; take their robot poses from the stream there.

    Args:
        prepared: The frames (their `camera_T_target` and camera times drive the estimate).
        stream: The robot's pose stream.
        times_s: Camera time of every data set frame (indexed like `prepared.indices`).
        max_gap_s: Longest stream gap interpolated across.

    A cross-validation fold calls this on its training frames, so each fold's offset is
    estimated without its held-out frames.

    Raises:
        InvalidInputError: If a used frame has no time.
    """
    times = frame_times(prepared, times_s)
    offset = estimate_time_offset(
        stream, times, prepared.camera_T_target, setup=prepared.setup, max_gap_s=max_gap_s
    )
    moved = shifted(prepared, stream, times, offset.seconds, max_gap_s=max_gap_s)
    alignment = StreamAlignment(
        stream=stream, times_s=tuple(times_s), max_gap_s=max_gap_s, offset=offset
    )
    return dataclasses.replace(moved, alignment=alignment)


def realigned(prepared: PreparedFrames) -> PreparedFrames:
    """The frames with the offset estimated again from them alone (unchanged without a stream)."""
    a = prepared.alignment
    if a is None:
        return prepared
    return align_to_stream(prepared, a.stream, a.times_s, max_gap_s=a.max_gap_s)


def poses_at_offset(prepared: PreparedFrames, offset_s: float) -> tuple[Pose | None, ...]:
    """Each used frame's robot pose from the aligned stream at `offset_s` (None: outside it).

    Without a stream alignment the frames' own `base_T_flange`.
    """
    a = prepared.alignment
    if a is None:
        return prepared.base_T_flange
    times = frame_times(prepared, a.times_s)
    rot, trans, valid = a.stream.at(times - offset_s, max_gap_s=a.max_gap_s)
    return tuple(Pose(rot[i], trans[i]) if valid[i] else None for i in range(len(times)))


def with_offset_covariance(
    covariance: FloatArray | None, offset: TimeOffset | None
) -> FloatArray | None:
    """The mount covariance at a fixed offset plus the offset's share `g g^T var(s)`."""
    if covariance is None or offset is None:
        return covariance
    g = np.asarray(offset.mount_sensitivity, dtype=np.float64)
    return np.asarray(covariance, dtype=np.float64) + np.outer(g, g) * offset.std_seconds**2


__all__ = [
    "FrameStatus",
    "PreparedFrames",
    "StreamAlignment",
    "align_to_stream",
    "check_board_layout",
    "frame_times",
    "poses_at_offset",
    "prepare_dataset",
    "prepare_frames",
    "realigned",
    "shifted",
    "subset",
    "with_offset_covariance",
]
