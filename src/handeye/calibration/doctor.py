"""The doctor: catch the input mistakes that turn into a confident wrong answer.

`examine(prepared)` runs between the prepare and fit stages, on the usable frames, and returns
the frames the solve should use (duplicates counted once) and what it found. Every finding has
a stable `code`, a level and a fix in plain words:

| code | level | what the data show |
|---|---|---|
| `duplicate_frames` | CHECK | frames repeat earlier frames exactly (same robot pose and same corners or tracker pose); they are dropped, never counted twice |
| `pairing_shifted` | FAIL | images fit the robot poses of other frames (shifted by k, or from one frame on: a dropped frame), by the screw-congruence angle test |
| `pairing_swapped` | CHECK | two frames fit each other's robot poses (the solve's outlier test rejects them) |
| `poses_inverted` | FAIL | the robot poses fit only when inverted (flange_T_base given) |
| `setup_swapped` | FAIL | the data fit the other setup (eye-in-hand vs eye-to-hand) |
| `rotation_transposed` | FAIL | the robot rotations fit only when transposed |
| `quaternion_order` | FAIL | the robot rotations fit only with the quaternion read in the other order |
| `camera_poses_inverted` | FAIL | tracker poses fit only when inverted (target_T_camera given) |
| `units_mm_as_m` | FAIL | robot translations are 1000x too large for the camera's view (millimetres given as metres) |
| `units_m_as_mm` | FAIL | robot translations are 1000x too small (metres given where millimetres were expected) |
| `target_scale` | FAIL / CHECK | the target measures another size than given (scale off by more than `SCALE_FAIL` / `SCALE_CHECK` and by more than 5 / 3 standard deviations), when a scale is what the data show (`ChainFit.scale_explains`: freeing it halves the translation misfit, and the rotations fit far better than paired at random) |

After the fit, `handeye.calibration.assess.unexplained_fit` adds the catch-all
`unexplained_fit` (FAIL) when no FAIL was found and the chain misfits by more than any noise
explains.

Method (`handeye.solvers.scaled_chain`): the pairing test compares the rotation angle of
every robot motion with that of the camera motion (independent of the mount, of the setup and of
the pose conventions). The convention tests fit the chain with a free camera-side scale under
each interpretation (as given, poses inverted = the other setup, rotations transposed, the
quaternion in the other order, tracker poses inverted) and FAIL when one explains the data
`FAR_BETTER` times better than the data as given and the data as given fit worse than
`MIN_BAD_SCORE_M`. Inverted poses and the other setup give the same chain; they are told apart
by where the solved transforms lie: solved that way, a mount closer to its frame than the target
is to its own is an eye-in-hand mount (a camera on the flange, a target out in the cell), the
reverse an eye-to-hand one. The scale of the best interpretation measures the
target against the robot's metres. The convention and scale tests fit a 6-DOF chain: on a
one-axis or translation-only pose set (a SCARA arm, a gantry: `handeye.solvers.motion`) the
chain leaves a translation open and the fit cannot tell conventions or scale apart, so they
are skipped there (the pairing and duplicate tests still run).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handeye.calibration.prepare import PreparedFrames, subset
from handeye.choices import Setup
from handeye.errors import HandEyeError
from handeye.findings import Code, Finding, Level, worst_level
from handeye.geometry import Pose
from handeye.geometry.rotations import matrices_from_quats_xyzw, quats_xyzw_from_matrices
from handeye.solvers.pnp import pnp_candidates
from handeye.solvers.scaled_chain import ChainFit, Mats, fit_chain
from handeye.targets import Chessboard, Target

MIN_FRAMES_FOR_CONVENTIONS = 5
"""Fewer frames leave too few residual degrees of freedom to compare interpretations."""

FAR_BETTER = 4.0
"""An interpretation must fit this many times better than the data as given to FAIL them."""

MIN_BAD_SCORE_M = 0.002
"""The data as given must fit worse than this (chain residual, metres) before a FAIL."""

SCALE_FAIL = 0.03
"""A target scale off by more than this fraction (and 5 sigma) FAILs."""

SCALE_CHECK = 0.01
"""A target scale off by more than this fraction (and 3 sigma) asks for a CHECK."""

UNIT_RATIO_MIN = 300.0
"""A scale beyond this factor (or below its inverse) is a unit mistake, not a target size."""

SMALL_ROBOT_SPREAD_M = 0.005
"""Robot translations spreading less than this look like metres read as millimetres."""

PAIRING_MIN_MISMATCH_RAD = math.radians(1.0)
"""The motion angles must disagree by more than this (median) before pairing is in doubt."""

PAIRING_FAR_BETTER = 3.0
"""A re-pairing must agree this many times better (median angle mismatch) to FAIL the pairing."""

MAX_SHIFT = 3
"""Whole-set shifts tried: +-1 .. +-MAX_SHIFT frames."""

MAX_PAIRS = 5000
"""Frame pairs used by the pairing test (all pairs up to this many, else a fixed sample)."""

_HALF_TURN_Z = np.diag([-1.0, -1.0, 1.0])

DUPLICATE_TOL = 1e-9
"""Poses (metres, rotation matrix entries) and corners (pixels / 1e3) equal within this repeat."""


# ---- duplicates ---------------------------------------------------------------------------------


def _frame_key(prepared: PreparedFrames, k: int) -> tuple[float, ...]:
    g = prepared.base_T_flange[k].as_matrix()[:3].ravel()
    det = prepared.detections[k]
    side = (
        prepared.camera_T_target[k].as_matrix()[:3].ravel()
        if det is None
        else np.concatenate([det.ids.astype(float), det.pixels.ravel() / 1e3])
    )
    return tuple(np.round(np.concatenate([g, side]) / DUPLICATE_TOL).astype(np.int64).tolist())


def find_duplicates(prepared: PreparedFrames) -> dict[int, int]:
    """Positions (among used frames) that repeat an earlier frame exactly -> that frame."""
    first: dict[tuple[float, ...], int] = {}
    repeats: dict[int, int] = {}
    for k in range(prepared.n_used):
        key = _frame_key(prepared, k)
        if key in first:
            repeats[k] = first[key]
        else:
            first[key] = k
    return repeats


def drop_frames(prepared: PreparedFrames, reasons: dict[int, str]) -> PreparedFrames:
    """The prepared frames without the used positions in `reasons` (their status says why)."""
    keep = [k for k in range(prepared.n_used) if k not in reasons]
    by_index = {prepared.indices[k]: why for k, why in reasons.items()}
    status = tuple(
        dataclasses.replace(s, used=False, reason=by_index[s.index]) if s.index in by_index else s
        for s in prepared.status
    )

    # `subset` keeps every per-frame sequence parallel (the joints too).
    return subset(dataclasses.replace(prepared, status=status), keep)


def _duplicates(prepared: PreparedFrames) -> tuple[PreparedFrames, list[Finding]]:
    repeats = find_duplicates(prepared)
    if not repeats:
        return prepared, []
    idx = prepared.indices
    pairs = [(idx[k], idx[j]) for k, j in sorted(repeats.items())]
    shown = ", ".join(f"{a} = {b}" for a, b in pairs[:6]) + (" ..." if len(pairs) > 6 else "")
    finding = Finding(
        code=Code.DUPLICATE_FRAMES,
        level=Level.CHECK,
        message=(
            f"{len(pairs)} frame(s) repeat earlier frames exactly (same robot pose and same "
            f"target observation: {shown}); each is counted once"
        ),
        fix="remove the repeated frames from the data set (a repeat adds no information)",
        frames=tuple(a for a, _ in pairs),
    )
    reasons = {k: f"duplicate of frame {idx[j]}" for k, j in repeats.items()}
    return drop_frames(prepared, reasons), [finding]


# ---- pairing ------------------------------------------------------------------------------------


def _pair_sample(n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    i, j = np.triu_indices(n, k=1)
    if len(i) > MAX_PAIRS:
        pick = np.sort(np.random.default_rng(0).choice(len(i), size=MAX_PAIRS, replace=False))
        i, j = i[pick], j[pick]
    return i.astype(np.int64), j.astype(np.int64)


def _angles(r: Mats, i: NDArray[np.int64], j: NDArray[np.int64]) -> Mats:
    """Relative rotation angles of frame pairs.

    `tr(R_i^T R_j) = tr(R_i R_j^T)` is the entry-wise product sum, so one formula serves the
    robot's `R_i^T R_j` and the camera's `R_i R_j^T`.
    """
    traces = np.einsum("kab,kab->k", r[i], r[j])
    return np.asarray(np.arccos(np.clip((traces - 1.0) / 2.0, -1.0, 1.0)))


class _Pairing:
    """Angle mismatch of candidate pairings over a fixed sample of frame pairs.

    For a symmetric board a frame's numbering may start from either end (its target frame
    turned by a half turn about z), so a pair's camera motion is one of two; the one closer to
    the robot motion's angle counts.
    """

    def __init__(self, robot: Mats, camera: Mats, *, symmetric: bool = False) -> None:
        self.n = len(robot)
        self.i, self.j = _pair_sample(self.n)
        self.robot = _angles(robot, self.i, self.j)
        self.camera_r = camera
        self.turned = np.einsum("kab,bc->kac", camera, _HALF_TURN_Z) if symmetric else None

    def mismatch(self, pairing: NDArray[np.int64]) -> Mats:
        """Per sampled pair |theta_A - theta_B| (NaN where a frame is unpaired)."""
        pi, pj = pairing[self.i], pairing[self.j]
        ok = (pi >= 0) & (pj >= 0)
        out = np.full(len(self.i), np.nan)
        d = np.abs(self.robot[ok] - _angles(self.camera_r, pi[ok], pj[ok]))
        if self.turned is not None:
            cross = np.einsum("kab,kab->k", self.camera_r[pi[ok]], self.turned[pj[ok]])
            other = np.arccos(np.clip((cross - 1.0) / 2.0, -1.0, 1.0))
            d = np.minimum(d, np.abs(self.robot[ok] - other))
        out[ok] = d
        return out

    def per_frame(self, d: Mats) -> Mats:
        """Median mismatch of each frame over its sampled pairs."""
        out = np.full(self.n, np.nan)
        for k in range(self.n):
            sel = (self.i == k) | (self.j == k)
            vals = d[sel]
            vals = vals[np.isfinite(vals)]
            if vals.size:
                out[k] = float(np.median(vals))
        return out


def _candidates(prepared: PreparedFrames) -> list[tuple[str, NDArray[np.int64]]]:
    """Re-pairings to try: whole-set shifts, and a shift from one frame on (a dropped frame)."""
    n, idx = prepared.n_used, prepared.indices
    base = np.arange(n)
    out: list[tuple[str, NDArray[np.int64]]] = []
    for s in range(1, MAX_SHIFT + 1):
        for sign in (1, -1):
            p = base + sign * s
            p[(p < 0) | (p >= n)] = -1
            out.append((f"each image belongs to the robot pose {sign * s:+d} frame(s) away", p))
    for k in range(1, n - 1):
        for sign in (1, -1):
            p = base.copy()
            p[k:] += sign
            p[(p < 0) | (p >= n)] = -1
            out.append(
                (
                    f"from frame {idx[k]} on, each image belongs to the robot pose {sign:+d} "
                    "frame away (a frame missing in one of the two streams)",
                    p,
                )
            )
    return out


def _pairing(prepared: PreparedFrames) -> list[Finding]:
    n = prepared.n_used
    if n < MIN_FRAMES_FOR_CONVENTIONS:
        return []
    robot = np.array([p.rotation for p in prepared.base_T_flange])
    camera = np.array([p.rotation for p in prepared.camera_T_target])
    test = _Pairing(robot, camera, symmetric=_board_flip(prepared.target) is not None)
    d0 = test.mismatch(np.arange(n))
    m0 = float(np.nanmedian(d0))
    if m0 > PAIRING_MIN_MISMATCH_RAD:
        scored = [
            (float(np.nanmedian(d)), what, p)
            for what, p in _candidates(prepared)
            if np.isfinite(d := test.mismatch(p)).any()
        ]
        if scored:
            best, what, p = min(scored, key=lambda s: s[0])
            if best * PAIRING_FAR_BETTER < m0:
                moved = tuple(prepared.indices[k] for k in range(n) if p[k] != k)
                return [
                    Finding(
                        code=Code.PAIRING_SHIFTED,
                        level=Level.FAIL,
                        message=(
                            f"the images are paired with the wrong robot poses: {what}; robot "
                            f"and camera motions then agree to {math.degrees(best):.2f} deg "
                            f"(median), as given they disagree by {math.degrees(m0):.2f} deg"
                        ),
                        fix="re-pair images and robot poses (check the capture order, a "
                        "skipped or extra image, or the timestamps)",
                        frames=moved,
                    )
                ]
    return _swaps(test, d0, prepared)


def _swaps(test: _Pairing, d0: Mats, prepared: PreparedFrames) -> list[Finding]:
    per = test.per_frame(d0)
    floor = float(np.nanmedian(per))
    bad = [k for k in range(test.n) if per[k] > max(PAIRING_MIN_MISMATCH_RAD, 5.0 * floor)]
    found: list[Finding] = []
    used: set[int] = set()
    for a in bad:
        for b in bad:
            if b <= a or a in used or b in used:
                continue
            p = np.arange(test.n)
            p[a], p[b] = b, a
            after = test.per_frame(test.mismatch(p))
            if max(after[a], after[b]) < max(PAIRING_MIN_MISMATCH_RAD, 5.0 * floor) / 2.0:
                used.update((a, b))
                ia, ib = prepared.indices[a], prepared.indices[b]
                found.append(
                    Finding(
                        code=Code.PAIRING_SWAPPED,
                        level=Level.CHECK,
                        message=(
                            f"frames {ia} and {ib} look swapped: each image fits the other's "
                            f"robot pose (motion angles agree to {math.degrees(max(after[a], after[b])):.2f} "
                            f"deg swapped, {math.degrees(min(per[a], per[b])):.2f} deg as given)"
                        ),
                        fix=f"swap the images (or poses) of frames {ia} and {ib}",
                        frames=(ia, ib),
                    )
                )
    return found


# ---- conventions and scale ----------------------------------------------------------------------


def _inv(m: Mats) -> Mats:
    return np.asarray(np.linalg.inv(m), dtype=np.float64)


def _board_flip(target: Target | None) -> Mats | None:
    """A symmetric chessboard's other numbering as a transform of its target frame, or None.

    Renumbering id k as n - 1 - k maps the corner (x, y) to (W - x, H - y), W and H the
    board's extent: `C_other = C @ F` with F a half turn about z plus (W, H, 0).
    """
    if not isinstance(target, Chessboard) or not target.symmetric:
        return None
    flip = np.eye(4)
    flip[:3, :3] = _HALF_TURN_Z
    flip[0, 3] = (target.cols - 1) * target.square_size_m
    flip[1, 3] = (target.rows - 1) * target.square_size_m
    return flip


def _chain(setup: Setup, b: Mats) -> Mats:
    return b if setup is Setup.EYE_IN_HAND else _inv(b)


def _transposed(b: Mats) -> Mats:
    out = b.copy()
    out[:, :3, :3] = np.transpose(b[:, :3, :3], (0, 2, 1))
    return out


def _requat(b: Mats, shift: int) -> Mats:
    out = b.copy()
    q = quats_xyzw_from_matrices(b[:, :3, :3])
    out[:, :3, :3] = matrices_from_quats_xyzw(np.roll(q, shift, axis=1))
    return out


Interpretation = Callable[[Mats, Mats], tuple[Mats, Mats]]


def _interpretations(pose_only: NDArray[np.bool_]) -> list[tuple[Code, Interpretation]]:
    def inverted_camera(b: Mats, c: Mats) -> tuple[Mats, Mats]:
        out = c.copy()
        out[pose_only] = _inv(c[pose_only])
        return b, out

    alternatives: list[tuple[Code, Interpretation]] = [
        (Code.POSES_INVERTED, lambda b, c: (_inv(b), c)),
        (Code.ROTATION_TRANSPOSED, lambda b, c: (_transposed(b), c)),
        (Code.QUATERNION_ORDER, lambda b, c: (_requat(b, 1), c)),
        (Code.QUATERNION_ORDER, lambda b, c: (_requat(b, -1), c)),
    ]
    if pose_only.any():
        alternatives.append((Code.CAMERA_POSES_INVERTED, inverted_camera))
    return alternatives


FIXES = {
    Code.POSES_INVERTED: (
        "the robot poses fit only inverted: they are flange_T_base, but base_T_flange (the "
        "flange in the robot base) is expected",
        "invert every base_T_flange (or fix the exporter that wrote them)",
    ),
    Code.SETUP_SWAPPED: (
        "the data fit the other setup",
        'set "setup" in dataset.json (or --setup when importing) to',
    ),
    Code.ROTATION_TRANSPOSED: (
        "the robot rotations fit only transposed (a row-/column-major mix-up)",
        "transpose the 3x3 rotation of every base_T_flange",
    ),
    Code.QUATERNION_ORDER: (
        "the robot rotations fit only with their quaternions read in the other order (w "
        "first vs w last)",
        "re-import with the quaternion order of the source (x, y, z, w vs w, x, y, z)",
    ),
    Code.CAMERA_POSES_INVERTED: (
        "the tracker poses fit only inverted: they are target_T_camera, but camera_T_target is "
        "expected",
        "invert every camera_T_target (or the tracker's transform direction)",
    ),
}


def _score_text(fit: ChainFit) -> str:
    rot = math.degrees(math.sqrt(float(np.mean(fit.rot_res_rad**2))))
    trans = 1000.0 * math.sqrt(float(np.mean(fit.trans_res_m**2)))
    kept = len(fit.trans_res_m)
    left_out = f" over {kept} of {fit.n_frames} frames" if kept < fit.n_frames else ""
    return f"{trans:.1f} mm / {rot:.2f} deg{left_out}"


LEVER_RATIO_TELLS = 2.0
"""Inverted robot poses and a mislabelled setup fit the chain equally; what tells them apart is
which lever is short: a camera or target on the flange lies closer to it than the other end
of the chain (target or camera) lies to the base. Levers within this ratio of each other
cannot tell, and the finding names both readings."""


def _inverted_or_swapped(setup: Setup, fit: ChainFit) -> tuple[Code, str, str]:
    """Code, message and fix for data that fit only with the robot poses inverted.

    Solved with inverted poses, the chain's `t_x` is the camera's lever and `t_y` the
    target's. The shorter one is on the flange: a short camera lever reads as eye-in-hand. When
    that reading is the labelled setup the poses are inverted, otherwise the setup is swapped.
    """
    other = Setup.EYE_TO_HAND if setup is Setup.EYE_IN_HAND else Setup.EYE_IN_HAND
    x, y = float(np.linalg.norm(fit.t_x_m)), float(np.linalg.norm(fit.t_y_m))
    reads_as = Setup.EYE_IN_HAND if x < y else Setup.EYE_TO_HAND
    near, far = ("flange", "base") if reads_as is Setup.EYE_IN_HAND else ("base", "flange")
    levers = (
        f"solved that way the camera lies {x:.2f} m from the {near} and the target "
        f"{y:.2f} m from the {far}"
    )
    code = Code.POSES_INVERTED if reads_as is setup else Code.SETUP_SWAPPED
    swap_fix = f"{FIXES[Code.SETUP_SWAPPED][1]} '{other.value}'"
    inverted_message, inverted_fix = FIXES[Code.POSES_INVERTED]
    if max(x, y) < LEVER_RATIO_TELLS * min(x, y):
        camera = "on the flange" if setup is Setup.EYE_IN_HAND else "fixed in the cell"
        return (
            code,
            "the data fit only with the robot poses inverted: either they are flange_T_base "
            f"(base_T_flange is expected) or the setup is {other.value}, not {setup.value}; "
            f"the chain's lengths cannot tell which ({levers})",
            f"if the camera is {camera}, {inverted_fix}; otherwise {swap_fix}",
        )
    if code is Code.POSES_INVERTED:
        return code, f"{inverted_message} ({levers})", inverted_fix
    return (
        code,
        f"the data fit {other.value}, not {setup.value} ({levers}; inverted robot poses fit "
        "the same way but would put them the other way round)",
        swap_fix,
    )


BRANCHES_APART_RAD = math.radians(1.0)
"""A PnP branch is another reading of a frame when its rotation differs from the pose the solve
chose by more than this (the two planar branches of a tilted board differ by about twice its
tilt; a frontal board's are one pose up to noise)."""


def _other_branches(prepared: PreparedFrames, c: Mats) -> Mats:
    """Each frame's other planar PnP branch (its own pose where it has none).

    The solve resolved the planar ambiguity through the robot poses as given; where their
    convention is wrong, so is that choice in the ambiguous frames. Each interpretation is
    fitted with both branches on offer (`fit_chain`'s `other`).
    """
    out = c.copy()
    camera = prepared.camera
    if camera is None:
        return out
    for k, detection in enumerate(prepared.detections):
        if detection is None:
            continue
        try:
            poses = pnp_candidates(camera, detection).candidates
        except HandEyeError:
            continue
        given = Pose.from_matrix(c[k])
        far = max(poses, key=lambda p: p.rotation_angle_to(given))
        if far.rotation_angle_to(given) > BRANCHES_APART_RAD:
            out[k] = far.as_matrix()
    return out


def _conventions(prepared: PreparedFrames) -> tuple[list[Finding], ChainFit | None]:
    """Findings of the convention tests, and the chain fit of the interpretation that won."""
    if prepared.n_used < MIN_FRAMES_FOR_CONVENTIONS:
        return [], None
    setup = prepared.setup
    b = np.array([p.as_matrix() for p in prepared.base_T_flange])
    c = np.array([p.as_matrix() for p in prepared.camera_T_target])
    lever = float(np.median(np.linalg.norm(c[:, :3, 3], axis=1)))
    flip = _board_flip(prepared.target)
    given = fit_chain(_chain(setup, b), c, lever_m=lever, flip=flip)
    if given.score_m <= MIN_BAD_SCORE_M:
        return [], given
    other = _other_branches(prepared, c)  # each reading below is offered both branches
    given = fit_chain(_chain(setup, b), c, lever_m=lever, flip=flip, other=other)
    pose_only = np.array([d is None for d in prepared.detections])
    best: tuple[Code, ChainFit] | None = None
    for code, interpret in _interpretations(pose_only):
        bb, cc = interpret(b, c)
        alternative = other.copy()
        alternative[pose_only] = cc[pose_only]
        fit = fit_chain(_chain(setup, bb), cc, lever_m=lever, flip=flip, other=alternative)
        if best is None or fit.score_m < best[1].score_m:
            best = (code, fit)
    if best is None or best[1].score_m * FAR_BETTER > given.score_m:
        return [], given
    code, fit = best
    message, fix = FIXES[code]
    if code is Code.POSES_INVERTED:
        code, message, fix = _inverted_or_swapped(setup, fit)
    finding = Finding(
        code=code,
        level=Level.FAIL,
        message=(
            f"{message}: chain residual {_score_text(fit)} that way, {_score_text(given)} as given"
        ),
        fix=fix,
    )
    return [finding], fit


def _square_text(target: Target | None, scale: float, std: float) -> tuple[str, str] | None:
    size = getattr(target, "square_size_m", None) or getattr(target, "tag_size_m", None)
    if size is None:
        return None
    what = "squares" if hasattr(target, "square_size_m") else "tags"
    field = "square_size_m" if what == "squares" else "tag_size_m"
    measured_size = 1000.0 * size * scale
    return (
        f"the {what} measure {measured_size:.2f} +- {1000.0 * size * std:.2f} mm, not the "
        f"{1000.0 * size:.2f} mm given",
        f"check {field} (measure the printed target; set {field} to {size * scale:.5f})",
    )


def _scale(prepared: PreparedFrames, fit: ChainFit) -> list[Finding]:
    s, std = fit.scale, fit.scale_std
    if not (math.isfinite(s) and s > 0.0) or not fit.scale_explains():
        return []  # a scale that does not make the data fit is not their mistake
    spread = float(np.ptp(np.array([p.translation for p in prepared.base_T_flange]), axis=0).max())
    if s > UNIT_RATIO_MIN or s < 1.0 / UNIT_RATIO_MIN:
        if s > UNIT_RATIO_MIN:
            code, what = (
                Code.UNITS_MILLIMETRES_AS_METRES,
                "1000x too large: millimetres given as metres",
            )
            fix = "give base_T_flange translations in metres (divide by 1000)"
        elif spread < SMALL_ROBOT_SPREAD_M:
            code, what = (
                Code.UNITS_METRES_AS_MILLIMETRES,
                "1000x too small: metres given where millimetres were expected",
            )
            fix = "give the importer millimetres (or put metres straight into dataset.json)"
        else:
            text = _square_text(prepared.target, s, std)
            message = "the target's size is 1000x off (millimetres given as metres?)"
            return [
                Finding(
                    code=Code.TARGET_SCALE,
                    level=Level.FAIL,
                    message=text[0] if text else message,
                    fix=text[1] if text else "give the target's sizes in metres",
                )
            ]
        return [
            Finding(
                code=code,
                level=Level.FAIL,
                message=(
                    f"the robot translations are {what} (the camera sees the target move "
                    f"{s:.0f}x as far as the robot says it moved)"
                    if s > 1
                    else f"the robot translations are {what} (the robot moved {1 / s:.0f}x "
                    "less than the camera saw)"
                ),
                fix=fix,
            )
        ]
    off = abs(s - 1.0)
    level = None
    if off > SCALE_FAIL and off > 5.0 * std:
        level = Level.FAIL
    elif off > SCALE_CHECK and off > 3.0 * std:
        level = Level.CHECK
    if level is None:
        return []
    text = _square_text(prepared.target, s, std)
    if text is None:
        text = (
            f"the tracker's translations are {s:.4f} +- {std:.4f} times what the robot's "
            "motion needs",
            "check the marker size configured in the tracker",
        )
    return [Finding(code=Code.TARGET_SCALE, level=level, message=text[0], fix=text[1])]


@dataclass(frozen=True, slots=True, kw_only=True)
class Examination:
    """What `examine` found, and the frames the solve should use.

    Attributes:
        prepared: The frames to solve (duplicates dropped).
        findings: In the order found.
        scale: The measured target scale (1: as given), or None when not measured.
        scale_std: Its standard deviation.
    """

    prepared: PreparedFrames
    findings: tuple[Finding, ...]
    scale: float | None = None
    scale_std: float | None = None

    @property
    def level(self) -> Level:
        """The worst level found."""
        return worst_level(self.findings)


def examine(prepared: PreparedFrames) -> Examination:
    """Look for the user's mistakes in prepared frames (module docstring)."""
    prepared, findings = _duplicates(prepared)
    degenerate = prepared.motion is not None and prepared.motion.motion_class.degenerate
    conventions, fit = ([], None) if degenerate else _conventions(prepared)
    findings.extend(conventions)
    if not conventions:
        findings.extend(_pairing(prepared))
    pairing = (Code.PAIRING_SHIFTED, Code.PAIRING_SWAPPED)
    if fit is not None and not any(f.code in pairing for f in findings):
        findings.extend(_scale(prepared, fit))
    return Examination(
        prepared=prepared,
        findings=tuple(findings),
        scale=None if fit is None else fit.scale,
        scale_std=None if fit is None else fit.scale_std,
    )


__all__ = [
    "FAR_BETTER",
    "MIN_BAD_SCORE_M",
    "SCALE_CHECK",
    "SCALE_FAIL",
    "Code",
    "Examination",
    "Finding",
    "Level",
    "drop_frames",
    "examine",
    "find_duplicates",
    "worst_level",
]
