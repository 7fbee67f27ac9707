"""Target pose per image (PnP) with the planar two-fold ambiguity and symmetric-board flips.

A planar target seen from afar has two poses that reproject almost equally well (IPPE's two
branches, mirror images about the line of sight). `pnp_candidates` keeps both; `resolve_pnp`
picks per frame the branch that agrees with the other frames through the hand-eye chain.

A chessboard whose inner-corner counts have the same parity (8x6, 9x7) looks the same after a
180° turn about its centre normal, and a detector may number its corners from the opposite end (id k becomes
n-1-k). `resolve_symmetric_flips` finds frames whose target pose, through the chain, is turned
by ~180° from the others and renumbers their detections.

Conventions:
    Chain `Y = G_i @ X @ C_i` with `C_i = camera_T_target[i]` (see `handeye.solvers.classic`).
    The consensus of per-frame target poses is the per-axis median translation and the
    chordal-mean rotation; a frame's deviation from it is `rotation angle +
    BRANCH_TRANS_WEIGHT_RAD_PER_M x translation distance` (1° counts as much as 10 mm). Reprojection RMS is the root mean
    squared Euclidean corner error in pixels.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from handeye._types import Points2, Points3
from handeye.camera import CameraModel
from handeye.choices import Method, Setup
from handeye.errors import InvalidInputError, SolverError
from handeye.geometry import Pose
from handeye.solvers.chain import (
    MIN_FRAMES,
    chain_poses,
    consensus_pose,
    require_equal_lengths,
    require_frames,
    spread_indices,
)
from handeye.solvers.classic import solve_chain
from handeye.targets.base import Detection
from handeye.units import deg_from_rad, mm_from_m

logger = logging.getLogger(__name__)

MIN_PNP_CORNERS = 4
"""Fewest corners for a planar PnP (IPPE)."""

AMBIGUITY_RATIO = 1.5
"""A view is ambiguous when its second branch's RMS < this x max(best RMS, AMBIGUITY_FLOOR_PX)."""

AMBIGUITY_FLOOR_PX = 0.05
"""Floor on the best RMS in the ambiguity test, pixels."""

DUPLICATE_BRANCH_ROT_RAD = 0.01
"""Refined branches closer than this in rotation (and DUPLICATE_BRANCH_TRANS_FRACTION) merge.

LM from the wrong IPPE branch often slides into the right one but stops short in the flat
valley of a near fronto-parallel view (1e-4 to 1e-3 rad apart, equal RMS to 1e-7 px); genuine
branches are mirror images, about twice the view tilt apart.
"""

DUPLICATE_BRANCH_TRANS_FRACTION = 0.01
"""Translation part of the merge test, as a fraction of the camera-to-target distance."""

BRANCH_TRANS_WEIGHT_RAD_PER_M = float(np.deg2rad(1.0) / 0.010)
"""Weight of translation against rotation in a frame's deviation from the consensus."""

RESOLVE_ROUNDS = 2
"""Fewest rounds of re-picking branches (each re-solves the mount from the current choices)."""

RESOLVE_MAX_ROUNDS = 5
"""Rounds continue past RESOLVE_ROUNDS while any choice still changes, up to this many."""

_LM_CRITERIA = (
    cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT,
    100,
    float(np.finfo(np.float64).eps),
)

PLANAR_TOL_M = 1e-9
"""Largest out-of-plane spread of object points for IPPE."""

MIN_ITERATIVE_PNP_CORNERS = 6
"""Fewest corners for OpenCV's iterative (non-planar) PnP in `pnp_pose`."""

FLIP_PAIR_ANGLE_TOL_RAD = float(np.deg2rad(3.0))
"""Relative robot and camera motions agree when their rotation angles differ by less."""

FLIP_REJECT_ROT_RAD = float(np.deg2rad(10.0))
"""A frame whose best numbering is further than this from the consensus is rejected."""

FLIP_REJECT_TRANS_M = 0.1
"""A frame whose best numbering is further than this from the consensus is rejected."""


@dataclass(frozen=True, slots=True, kw_only=True)
class PnPCandidates:
    """The pose hypotheses of one view, best reprojection first.

    Attributes:
        candidates: `camera_T_target` hypotheses (1 or 2), sorted by `rms_px`.
        rms_px: Reprojection RMS of each candidate, pixels.
        ambiguous: True when the second branch explains the corners almost as well
            (`rms_px[1] < AMBIGUITY_RATIO x max(rms_px[0], AMBIGUITY_FLOOR_PX)`).
    """

    candidates: tuple[Pose, ...]
    rms_px: tuple[float, ...]
    ambiguous: bool

    def __post_init__(self) -> None:
        if not self.candidates or len(self.candidates) != len(self.rms_px):
            msg = (
                f"PnP candidates: expected >= 1 candidate with one RMS each, got "
                f"{len(self.candidates)} candidates and {len(self.rms_px)} RMS values"
            )
            raise InvalidInputError(msg)

    @property
    def best(self) -> Pose:
        """The candidate with the lowest reprojection RMS."""
        return self.candidates[0]


def _rms_px(camera: CameraModel, pose: Pose, points: Points3, pixels: Points2) -> float:
    projected = camera.project_target(pose, points)
    return float(np.sqrt(np.mean(np.sum((projected - pixels) ** 2, axis=1))))


def _is_planar(points: Points3) -> bool:
    centred = points - points.mean(axis=0)
    return bool(np.linalg.svd(centred, compute_uv=False)[-1] <= PLANAR_TOL_M * np.sqrt(len(points)))


def pnp_candidates(camera: CameraModel, detection: Detection) -> PnPCandidates:
    """Estimate the target pose of one view, keeping both planar branches.

    Uses `cv2.solvePnPGeneric(flags=SOLVEPNP_IPPE)` (SQPnP, one candidate, for non-planar
    object points), refines each branch with `cv2.solvePnPRefineLM` and drops duplicates.

    Args:
        camera: Intrinsics and distortion.
        detection: Corners of one image (pixels and target-frame metres).

    Returns:
        The candidates, best first.

    Raises:
        InvalidInputError: If the detection has fewer than MIN_PNP_CORNERS corners or PnP fails.
    """
    n = len(detection)
    if n < MIN_PNP_CORNERS:
        msg = f"detection: expected >= {MIN_PNP_CORNERS} corners for PnP, got {n}"
        raise InvalidInputError(msg)
    points = np.array(detection.object_points, dtype=np.float64)
    pixels = np.array(detection.pixels, dtype=np.float64)
    flags = cv2.SOLVEPNP_IPPE if _is_planar(points) else cv2.SOLVEPNP_SQPNP
    k, dist = np.array(camera.K), np.array(camera.dist)
    try:
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(points, pixels, k, dist, flags=flags)
    except cv2.error as err:
        msg = f"detection: PnP failed on {n} corners: {str(err).strip()}"
        raise InvalidInputError(msg) from err
    refined: list[Pose] = []
    for rvec, tvec in zip(rvecs, tvecs, strict=True):
        rvec, tvec = cv2.solvePnPRefineLM(
            points,
            pixels,
            k,
            dist,
            np.array(rvec, dtype=np.float64),
            np.array(tvec, dtype=np.float64),
            criteria=_LM_CRITERIA,
        )
        if np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec)):
            refined.append(
                Pose(
                    np.asarray(cv2.Rodrigues(rvec)[0], dtype=np.float64),
                    np.asarray(tvec, dtype=np.float64).reshape(3),
                )
            )
    if not refined:
        msg = f"detection: PnP returned no finite pose for {n} corners"
        raise InvalidInputError(msg)
    errors = [_rms_px(camera, p, points, pixels) for p in refined]
    poses: list[Pose] = []
    rms_list: list[float] = []
    for index in np.argsort(errors, kind="stable"):
        pose = refined[int(index)]
        trans_tol = DUPLICATE_BRANCH_TRANS_FRACTION * float(np.linalg.norm(pose.translation))
        if any(
            pose.is_close(p, rot_tol_rad=DUPLICATE_BRANCH_ROT_RAD, trans_tol_m=trans_tol)
            for p in poses
        ):
            continue
        poses.append(pose)
        rms_list.append(float(errors[int(index)]))
    rms = tuple(rms_list)
    ambiguous = len(rms) > 1 and rms[1] < AMBIGUITY_RATIO * max(rms[0], AMBIGUITY_FLOOR_PX)
    return PnPCandidates(candidates=tuple(poses), rms_px=rms, ambiguous=bool(ambiguous))


def pnp_pose(camera: CameraModel, detection: Detection) -> Pose:
    """Best single-view pose of a detection (planar: IPPE, then iterative refinement).

    Unlike `pnp_candidates` this keeps one branch (OpenCV's best) and falls back to the
    iterative solver for non-planar points (>= 6 corners); the bundle adjustment starts from it.

    Raises:
        SolverError: If OpenCV finds no pose.
    """
    obj = np.ascontiguousarray(detection.object_points, dtype=np.float64)
    img = np.ascontiguousarray(detection.pixels, dtype=np.float64)
    k, dist = np.array(camera.K), np.array(camera.dist)
    planar = len(obj) >= MIN_PNP_CORNERS and float(np.ptp(obj[:, 2])) < PLANAR_TOL_M
    ok = False
    rvec = tvec = None
    if planar:
        ok, rvec, tvec = cv2.solvePnP(obj, img, k, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok and len(obj) >= MIN_ITERATIVE_PNP_CORNERS:
        ok, rvec, tvec = cv2.solvePnP(obj, img, k, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok or rvec is None or tvec is None:
        msg = f"PnP: expected a pose from {len(obj)} corners, OpenCV found none"
        raise SolverError(msg)
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, dist, rvec, tvec)
    return Pose.from_rotvec(np.asarray(rvec).reshape(3), np.asarray(tvec).reshape(3))


@dataclass(frozen=True, slots=True, kw_only=True)
class PnPResolution:
    """The branch chosen per frame by `resolve_pnp`.

    Attributes:
        camera_T_target: The chosen pose per frame.
        branch: Index of the chosen candidate per frame (0 = best reprojection).
        branch_corrections: Frames whose chosen branch is not the best-reprojection one.
        ambiguous: Frames whose candidates were ambiguous.
    """

    camera_T_target: tuple[Pose, ...]
    branch: tuple[int, ...]
    branch_corrections: tuple[int, ...]
    ambiguous: tuple[int, ...]


SEED_MAX_FRAMES = 40
"""Most frames (evenly spread) the mount that picks PnP branches and board flips is solved on.

The mount only has to be good enough to tell a branch or a half turn (degrees, centimetres)
from the right one; 40 frames give that, and the closed form's cost grows with the square of
the frames (0.05 s per solve at 88 frames, 0.01 s at 40).
"""


def _deviation(pose: Pose, reference: Pose) -> float:
    return pose.rotation_angle_to(reference) + BRANCH_TRANS_WEIGHT_RAD_PER_M * (
        pose.translation_distance_to(reference)
    )


def _solve_mount(
    chain: Sequence[Pose], camera_T_target: Sequence[Pose], frames: Sequence[int], method: Method
) -> Pose:
    seed = [frames[k] for k in spread_indices(len(frames), SEED_MAX_FRAMES)]
    mount, _ = solve_chain([chain[i] for i in seed], [camera_T_target[i] for i in seed], method)
    return mount


def resolve_pnp(
    setup: Setup,
    base_T_flange: Sequence[Pose],
    candidates: Sequence[PnPCandidates],
    *,
    method: Method = Method.PARK,
) -> PnPResolution:
    """Pick each frame's PnP branch by consistency with the other frames.

    Seeds the mount with a closed-form solve on the unambiguous frames (all frames if fewer
    than 3 are unambiguous), forms the consensus target pose, and re-picks every frame's branch
    by minimum deviation from it. Later rounds re-solve on all frames with the current choices;
    at least RESOLVE_ROUNDS rounds, more (up to RESOLVE_MAX_ROUNDS) while a choice changes.
    Each closed-form solve uses at most `SEED_MAX_FRAMES` of those frames, evenly spread.

    Args:
        setup: Eye-in-hand or eye-to-hand.
        base_T_flange: Flange poses, one per frame.
        candidates: `pnp_candidates` output, one per frame.
        method: Closed-form method used for the seed.

    Returns:
        The chosen pose and branch per frame, corrected and ambiguous frame indices.

    Raises:
        InvalidInputError: If the lengths differ.
        DegenerateMotionError: If fewer than 3 frames are given.
        SolverError: If the seed solve fails.
    """
    setup = Setup.parse(setup)
    n = len(candidates)
    require_equal_lengths(base_T_flange, candidates, other_name="candidates")
    require_frames(n, what="frames to resolve PnP branches")
    chain = chain_poses(setup, base_T_flange)
    ambiguous = tuple(i for i, c in enumerate(candidates) if c.ambiguous)
    branch = [0] * n
    frames = [i for i in range(n) if i not in ambiguous]
    if len(frames) < MIN_FRAMES:
        frames = list(range(n))
    for round_index in range(RESOLVE_MAX_ROUNDS):
        chosen = [c.candidates[b] for c, b in zip(candidates, branch, strict=True)]
        mount = _solve_mount(chain, chosen, frames, method)
        consensus = consensus_pose([chain[i] @ mount @ chosen[i] for i in frames])
        previous = list(branch)
        for i, cand in enumerate(candidates):
            scores = [_deviation(chain[i] @ mount @ c, consensus) for c in cand.candidates]
            branch[i] = int(np.argmin(scores))
        logger.debug("PnP branch round %d: %s", round_index, branch)
        frames = list(range(n))
        if round_index + 1 >= RESOLVE_ROUNDS and branch == previous:
            break
    corrections = tuple(i for i, b in enumerate(branch) if b != 0)
    if corrections:
        logger.info("PnP branch corrected in frames %s", list(corrections))
    return PnPResolution(
        camera_T_target=tuple(c.candidates[b] for c, b in zip(candidates, branch, strict=True)),
        branch=tuple(branch),
        branch_corrections=corrections,
        ambiguous=ambiguous,
    )


class FlippableTarget(Protocol):
    """A target that may be symmetric under a 180° turn (e.g. `handeye.targets.Chessboard`)."""

    @property
    def symmetric(self) -> bool:
        """True when the target looks the same after a 180° turn about its centre normal."""
        ...

    def flip_detection(self, detection: Detection) -> Detection:
        """Renumber a detection as seen from the other end (id k -> n-1-k)."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameRejection:
    """A frame left out, with the reason."""

    index: int
    reason: str


@dataclass(frozen=True, slots=True, kw_only=True)
class FlipResolution:
    """Detections with consistent corner numbering (`resolve_symmetric_flips`).

    Attributes:
        detections: One per input frame, renumbered where flipped (rejected frames keep their
            input detection; leave them out downstream).
        flipped_indices: Frames whose detection was renumbered.
        rejected: Frames consistent with neither numbering.
        candidates: The PnP candidates of each returned detection (computed on the way; empty
            when nothing was resolved), for the caller's own PnP step.
    """

    detections: tuple[Detection, ...]
    flipped_indices: tuple[int, ...]
    rejected: tuple[FrameRejection, ...] = ()
    candidates: tuple[PnPCandidates, ...] = ()

    @property
    def rejected_indices(self) -> tuple[int, ...]:
        """Indices of the rejected frames."""
        return tuple(r.index for r in self.rejected)


def _seed_frames(chain: Sequence[Pose], poses: Sequence[Pose]) -> list[int]:
    """Largest set of frames whose relative motions agree (rotation angle is conjugation-invariant)."""
    n = len(poses)
    robot = np.array([g.rotation for g in chain])
    camera = np.array([c.rotation for c in poses])

    def angles(r: np.ndarray) -> np.ndarray:
        # tr(R_i^T R_j) = tr(R_i R_j^T): the entry-wise product sum serves both motions.
        return np.asarray(
            np.arccos(np.clip((np.einsum("iab,jab->ij", r, r) - 1.0) / 2.0, -1.0, 1.0))
        )

    agree = np.abs(angles(robot) - angles(camera)) < FLIP_PAIR_ANGLE_TOL_RAD
    np.fill_diagonal(agree, False)
    counts = agree.sum(axis=1)
    ref = int(np.argmax(counts))
    seed = [ref] + [j for j in range(n) if agree[ref, j] and counts[j] > counts[ref] / 2]
    return sorted(seed)


def resolve_symmetric_flips(
    setup: Setup,
    base_T_flange: Sequence[Pose],
    camera: CameraModel,
    detections: Sequence[Detection],
    *,
    target: FlippableTarget,
    method: Method = Method.PARK,
) -> FlipResolution:
    """Renumber detections of a symmetric board that were numbered from the opposite end.

    A renumbered view's target pose differs by 180° about the board-centre normal. Frames are
    seeded by pairwise motion consistency (the relative camera rotation angle must equal the
    relative robot rotation angle), the mount is solved on the seed, and every frame takes the
    numbering whose target pose (through the chain) is closer to the consensus; two rounds.
    Frames further than FLIP_REJECT_ROT_RAD / FLIP_REJECT_TRANS_M under both numberings are
    rejected.

    Args:
        setup: Eye-in-hand or eye-to-hand.
        base_T_flange: Flange poses, one per frame.
        camera: Intrinsics used for PnP.
        detections: One detection per frame.
        target: The board; nothing is changed unless `target.symmetric`.
        method: Closed-form method for the mount.

    Returns:
        The (re)numbered detections, flipped and rejected frames.

    Raises:
        InvalidInputError: If the lengths differ or a detection has too few corners.
        DegenerateMotionError: If fewer than 3 frames are given.
    """
    setup = Setup.parse(setup)
    n = len(detections)
    require_equal_lengths(base_T_flange, detections, other_name="detections")
    if not target.symmetric:
        return FlipResolution(detections=tuple(detections), flipped_indices=())
    require_frames(n, what="frames to resolve symmetric flips")
    chain = chain_poses(setup, base_T_flange)
    flipped_dets = [target.flip_detection(d) for d in detections]
    both = [
        (pnp_candidates(camera, d), pnp_candidates(camera, f))
        for d, f in zip(detections, flipped_dets, strict=True)
    ]
    options = [(given.best, flipped.best) for given, flipped in both]
    flip = [False] * n
    frames = _seed_frames(chain, [o[0] for o in options])
    if len(frames) < MIN_FRAMES:
        frames = list(range(n))
    rejected: dict[int, str] = {}
    for _ in range(RESOLVE_ROUNDS):
        chosen = [o[int(f)] for o, f in zip(options, flip, strict=True)]
        mount = _solve_mount(chain, chosen, frames, method)
        consensus = consensus_pose([chain[i] @ mount @ chosen[i] for i in frames])
        rejected = {}
        for i, option in enumerate(options):
            ys = [chain[i] @ mount @ c for c in option]
            scores = [_deviation(y, consensus) for y in ys]
            best = int(np.argmin(scores))
            flip[i] = bool(best)
            angle = ys[best].rotation_angle_to(consensus)
            dist = ys[best].translation_distance_to(consensus)
            if angle > FLIP_REJECT_ROT_RAD or dist > FLIP_REJECT_TRANS_M:
                rejected[i] = (
                    f"frame {i}: target pose under either corner numbering is far from the other "
                    f"frames' consensus: expected <= {deg_from_rad(FLIP_REJECT_ROT_RAD):.1f} deg "
                    f"and <= {mm_from_m(FLIP_REJECT_TRANS_M):.0f} mm, got "
                    f"{deg_from_rad(angle):.1f} deg and {mm_from_m(dist):.0f} mm (closer numbering)"
                )
        frames = [i for i in range(n) if i not in rejected]
        if len(frames) < MIN_FRAMES:
            break
    flipped = tuple(i for i in range(n) if flip[i] and i not in rejected)
    if flipped:
        logger.info("renumbered symmetric-board detections in frames %s", list(flipped))
    return FlipResolution(
        detections=tuple(flipped_dets[i] if i in flipped else detections[i] for i in range(n)),
        flipped_indices=flipped,
        rejected=tuple(FrameRejection(index=i, reason=r) for i, r in sorted(rejected.items())),
        candidates=tuple(both[i][int(i in flipped)] for i in range(n)),
    )


__all__ = [
    "AMBIGUITY_FLOOR_PX",
    "AMBIGUITY_RATIO",
    "BRANCH_TRANS_WEIGHT_RAD_PER_M",
    "SEED_MAX_FRAMES",
    "FlipResolution",
    "FlippableTarget",
    "FrameRejection",
    "PnPCandidates",
    "PnPResolution",
    "pnp_candidates",
    "pnp_pose",
    "resolve_pnp",
    "resolve_symmetric_flips",
]
