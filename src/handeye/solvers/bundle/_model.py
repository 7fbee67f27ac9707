"""The measurement model of the hand-eye bundle adjustment: residuals and analytic Jacobians.

Maths (see also `handeye.solvers.bundle`; SO(3) helpers in `._so3`):

One chain for both setups, `Y = G_i X C_i`, so the target in the camera is
`C_i = X^-1 G_i^-1 Y`. Eye-in-hand: `G_i = base_T_flange[i]`, `X = flange_T_camera`,
`Y = base_T_target`; eye-to-hand: `G_i = inv(base_T_flange[i])`, `X = base_T_camera`,
`Y = flange_T_target`. The true flange pose is the measured one corrected in the flange frame,
`base_T_flange_i = M_i (Exp(d_r), d_t)`, i.e. rotation `R_M Exp(d_r)` and translation
`t_M + R_M d_t`; `d_i = (d_r, d_t)` is a plain vector in R^6 (rad, m).

Perturbations (the covariance convention): `X <- (Exp(w) R_X, t_X + v)`, same for `Y`
(rotation about the parent frame's axes, additive translation); `d_i <- d_i + Dd`.

Every parameter moves `C_i` by a small left twist `(a, b)` in the camera frame,
`C_i <- (Exp(a), b) C_i`, i.e. a camera point moves by `dp = a x p + b = [-[p]x, I] (a; b)`.
With `Ad_L = [[R_L, 0], [[t_L]x R_L, R_L]]` for `L = (R_L, t_L)` the twist Jacobians are

- X: `(a; b) = -blockdiag(R_X^T, R_X^T) (w; v)`;
- Y: `(a; b) = Ad_Z (w; v - w x t_Y)`, which simplifies to `a = R_Z w`,
  `b = [t_C]x R_Z w + R_Z v`, with `Z = X^-1 G_i^-1` and `t_C` the translation of `C_i`;
- d_i: a body twist `eta` of the true flange pose, `eta_r = J_r(d_r) Dd_r`,
  `eta_t = Exp(d_r)^T Dd_t`, maps to `-Ad_{X^-1} eta` (eye-in-hand, because `G^-1` moves by
  `Exp(-eta)`) or `Ad_{X^-1 H} eta` (eye-to-hand, `G^-1 = H = base_T_flange`).

Pixels: `u = project(K, dist, p)` with `du/dp` and the intrinsics derivatives from
`cv2.projectPoints` (its Jacobian with respect to `tvec` at `rvec = tvec = 0` is `du/dp`).
Pose observations: residual `e = (log R_D, t_D)` of `D = C~^-1 C` with Jacobian
`blockdiag(J_r^-1(e_r), R_D) Ad_{C^-1}` with respect to the twist. Everything is vectorised
over frames and corners.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from handeye._types import FloatArray, IntArray
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import InvalidInputError, prefixed_errors
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel
from handeye.kinematics.corrections import (
    body_twists,
    corrected_model,
    parameter_axes_batch,
    prior_matrix,
    rotational_mask,
)
from handeye.solvers.bundle._so3 import (
    adjoint,
    hat,
    right_jacobian,
    right_jacobian_inv,
    so3_exp,
    so3_log,
)
from handeye.solvers.chain import camera_T_target_from_chain, require_equal_lengths
from handeye.targets.base import Detection

N_INTRINSICS = 9
"""Refinable intrinsics: fx, fy, cx, cy, k1, k2, p1, p2, k3."""


# ---- data and state ---------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class KinematicData:
    """What kinematic calibration needs of every frame: the joints and the constant tool.

    Attributes:
        arm: The nominal model (`base_T_flange` is its forward kinematics, up to a tool).
        joints: Joint positions per frame, radians, (n, joints).
        tool: `T_i = FK_nom(q_i)^-1 M_i` per frame, (n, 4, 4) (identity when `base_T_flange`
            is the nominal forward kinematics itself).
    """

    arm: ArmModel
    joints: FloatArray
    tool: FloatArray

    def subset(self, frames: IntArray) -> KinematicData:
        """The same for some frames, in the given order."""
        return KinematicData(arm=self.arm, joints=self.joints[frames], tool=self.tool[frames])

    def poses(
        self, full_delta: FloatArray, *, jacobian: bool, free: Sequence[int]
    ) -> tuple[FloatArray, FloatArray, FloatArray | None]:
        """Corrected measured poses `FK(q_i; nominal + delta) T_i` and their parameter twists.

        Returns:
            (rotations (n, 3, 3), translations (n, 3), body twists (n, 6, len(free)) of the
            free entries at those poses, or None without `jacobian`).
        """
        arm = corrected_model(self.arm, full_delta)
        idx = list(free)
        axes, points, tips = parameter_axes_batch(arm, self.joints)
        poses = tips @ self.tool
        m_R, m_t = poses[:, :3, :3], poses[:, :3, 3]
        if not jacobian:
            return m_R, m_t, None
        rot = rotational_mask(arm.n_joints)[idx]
        twists = body_twists(axes[:, idx], points[:, idx], rot, m_R, m_t)
        return m_R, m_t, twists

    def tool_deviations(self) -> tuple[FloatArray, FloatArray]:
        """Each frame's tool against the frames' medoid tool: (metres (n,), radians (n,)).

        The medoid (the tool closest to all others, over at most 50 evenly spread frames) is
        robust to a few frames whose pose and joints were read at different instants.
        """
        n = len(self.tool)
        sample = np.unique(np.linspace(0, n - 1, min(n, 50)).round().astype(int))

        def distances(ref: FloatArray) -> tuple[FloatArray, FloatArray]:
            rel = np.linalg.inv(ref)[None] @ self.tool
            trans = np.linalg.norm(rel[:, :3, 3], axis=1)
            cos = np.clip((np.trace(rel[:, :3, :3], axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
            return trans, np.arccos(cos)

        scores = [float(np.sum(sum(distances(self.tool[k])))) for k in sample]
        return distances(self.tool[int(sample[int(np.argmin(scores))])])

    def prior_information(self, free: Sequence[int]) -> FloatArray:
        """Prior information of the free entries (`corrections.prior_matrix`), (k, k)."""
        return prior_matrix(self.arm, free)


def kinematic_data(
    arm: ArmModel, joints: Sequence[Sequence[float]], base_T_flange: Sequence[Pose]
) -> KinematicData:
    """Joints and tools of every frame (tools from the reported poses).

    Raises:
        InvalidInputError: If the counts differ or a frame's joints do not fit the arm.
    """
    require_equal_lengths(base_T_flange, joints, other_name="joints_rad")
    rows = []
    for index, j in enumerate(joints):
        with prefixed_errors(f"frame {index}: joints_rad"):
            rows.append(arm.checked_joints(j))
    q = np.array(rows, dtype=np.float64).reshape(-1, arm.n_joints)
    tool = np.array(
        [
            np.linalg.inv(arm.flange_matrix(qi)) @ m.as_matrix()
            for qi, m in zip(q, base_T_flange, strict=True)
        ]
    ).reshape(-1, 4, 4)
    return KinematicData(arm=arm, joints=q, tool=tool)


@dataclass(frozen=True, slots=True, kw_only=True)
class IndexedPrior:
    """A Gaussian prior on one global pose parameter (`handeye.data.priors`).

    Attributes:
        index: Global parameter index, 0-11 (mount `(w, v)`, target pose `(w, v)`).
        value: Prior mean: a translation component (m), or a rotation-vector component (rad)
            for indices 0-2 and 6-8.
        std: Standard deviation, same unit (> 0).
    """

    index: int
    value: float
    std: float

    @property
    def is_rotation(self) -> bool:
        """Whether the parameter is a rotation-vector component."""
        return self.index % 6 < 3


def prior_terms(
    priors: Sequence[IndexedPrior],
    x_R: FloatArray,
    x_t: FloatArray,
    y_R: FloatArray,
    y_t: FloatArray,
) -> tuple[FloatArray, FloatArray, float]:
    """Information (12, 12), gradient half (12,) and whitened cost of pose-parameter priors.

    A translation prior's residual is the component itself (Jacobian 1 on its `v`); a rotation
    prior's is the rotation-vector component `log(R)_k`, whose Jacobian with respect to the
    left perturbation `w` is row k of `J_l^-1(log R) = J_r^-1(-log R)`.
    """
    info = np.zeros((12, 12))
    grad = np.zeros(12)
    total = 0.0
    rotations = (x_R, y_R)
    translations = (x_t, y_t)
    for prior in priors:
        block, k = divmod(prior.index, 6)
        row = np.zeros(12)
        if k < 3:
            phi = so3_log(rotations[block])
            row[6 * block : 6 * block + 3] = right_jacobian_inv(-phi)[k]
            residual = float(phi[k]) - prior.value
        else:
            row[prior.index] = 1.0
            residual = float(translations[block][k - 3]) - prior.value
        weight = 1.0 / prior.std**2
        info += weight * np.outer(row, row)
        grad += weight * residual * row
        total += weight * residual**2
    return info, grad, total


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class ModelData:
    """Observations of the active frames (frames are numbered 0 .. n_frames - 1 here).

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        meas_R: Measured `base_T_flange` rotations, (n, 3, 3).
        meas_t: Measured `base_T_flange` translations, metres, (n, 3).
        corner_frame: Frame index of every corner, sorted ascending, (Nc,).
        corner_obj: Corner positions in the target frame, metres, (Nc, 3).
        corner_uv: Observed pixels, (Nc, 2).
        pose_frame: Frame index of every pose observation, (Np,).
        pose_R: Observed `camera_T_target` rotations, (Np, 3, 3).
        pose_t: Observed `camera_T_target` translations, metres, (Np, 3).
        camera: Camera model (fixed intrinsics, or the starting point of their refinement).
        kin: Joints and tools for kinematic calibration (None: no joints).
        priors: Priors on pose parameters (the user's and the gauges of open directions).
        target_scale_std: Prior standard deviation of the target's scale factor (relative;
            used when the state estimates it, `ModelState.target_scale`).
    """

    setup: Setup
    meas_R: FloatArray
    meas_t: FloatArray
    corner_frame: IntArray
    corner_obj: FloatArray
    corner_uv: FloatArray
    pose_frame: IntArray
    pose_R: FloatArray
    pose_t: FloatArray
    camera: CameraModel
    kin: KinematicData | None = None
    priors: tuple[IndexedPrior, ...] = ()
    target_scale_std: float = 0.0
    _pixel_frames: IntArray = field(init=False, repr=False)
    _corner_starts: IntArray = field(init=False, repr=False)
    _slot: tuple[IntArray, IntArray, int, bool] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        frames = np.asarray(np.unique(self.corner_frame), dtype=np.int64)
        object.__setattr__(self, "_pixel_frames", frames)
        starts = np.asarray(np.searchsorted(self.corner_frame, frames), dtype=np.int64)
        object.__setattr__(self, "_corner_starts", starts)
        # Each corner's slot in a (pixel frame, corner) grid padded to the largest frame; a
        # grid without padding (every frame with the same number of corners) is a reshape.
        counts = np.diff(np.append(starts, len(self.corner_frame)))
        row = np.repeat(np.arange(len(frames)), counts)
        col = np.arange(len(self.corner_frame)) - np.repeat(starts, counts)
        width = int(counts.max()) if len(counts) else 0
        object.__setattr__(self, "_slot", (row, col, width, bool(np.all(counts == width))))

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.meas_R.shape[0])

    @property
    def n_corners(self) -> int:
        """Number of corners over all frames."""
        return int(self.corner_frame.shape[0])

    @property
    def n_poses(self) -> int:
        """Number of pose-only observations."""
        return int(self.pose_frame.shape[0])

    @property
    def pixel_frames(self) -> IntArray:
        """Frames with at least one corner, ascending."""
        return self._pixel_frames

    @property
    def corner_starts(self) -> IntArray:
        """Start offset of each pixel frame's corners (for `np.add.reduceat`)."""
        return self._corner_starts

    def corners_per_frame(self) -> IntArray:
        """Number of corners of every frame, (n,)."""
        return np.asarray(np.bincount(self.corner_frame, minlength=self.n_frames), dtype=np.int64)

    def _grid(self, values: FloatArray) -> FloatArray:
        """Per-corner values (Nc, r, k) as (pixel frames, width * r, k), zero-padded."""
        row, col, width, uniform = self._slot
        r, k = values.shape[1:]
        if uniform:
            return values.reshape(len(self._pixel_frames), width * r, k)
        grid = np.zeros((len(self._pixel_frames), width, r, k))
        grid[row, col] = values
        return grid.reshape(len(self._pixel_frames), width * r, k)

    def frame_gram(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """`sum_c a_c^T b_c` over each frame's corners, (n, ka, kb) (0 without corners).

        `a` (Nc, r, ka), `b` (Nc, r, kb): one matrix product per frame instead of one per
        corner (the corners are grouped by frame).
        """
        out = np.zeros((self.n_frames, a.shape[2], b.shape[2]))
        if a.shape[0]:
            out[self._pixel_frames] = np.matmul(
                np.transpose(self._grid(a), (0, 2, 1)), self._grid(b)
            )
        return out

    def frame_apply(self, a: FloatArray, per_frame: FloatArray) -> FloatArray:
        """`a_c @ per_frame[frame of c]` for every corner, (Nc, r, k2); `per_frame` (n, k, k2)."""
        if a.shape[0] == 0:
            return np.zeros((0, a.shape[1], per_frame.shape[2]))
        row, col, width, uniform = self._slot
        r = a.shape[1]
        product = np.matmul(self._grid(a), per_frame[self._pixel_frames])
        product = product.reshape(len(self._pixel_frames), width, r, -1)
        out = product.reshape(-1, r, product.shape[3]) if uniform else product[row, col]
        return np.asarray(out, dtype=np.float64)

    def frame_sums(self, values: FloatArray) -> FloatArray:
        """Sum per-corner values (Nc, ...) over each frame's corners, (n, ...) (0 without)."""
        out = np.zeros((self.n_frames, *values.shape[1:]))
        if values.shape[0]:
            out[self.pixel_frames] = np.add.reduceat(values, self.corner_starts, axis=0)
        return out

    def frame_rms_px(self, pixel_residuals: FloatArray) -> FloatArray:
        """Pixel RMS per coordinate of every frame from (Nc, 2) residuals (NaN without corners)."""
        counts = self.corners_per_frame()
        sq = self.frame_sums(np.sum(pixel_residuals**2, axis=1))
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.asarray(np.where(counts > 0, np.sqrt(sq / (2.0 * counts)), np.nan))

    def subset(self, frames: Sequence[int] | IntArray) -> ModelData:
        """Data restricted to `frames` (renumbered 0 .. len(frames) - 1, in the given order)."""
        frames = np.asarray(frames, dtype=np.int64)
        remap = -np.ones(self.n_frames, dtype=np.int64)
        remap[frames] = np.arange(len(frames))
        keep_c = remap[self.corner_frame] >= 0
        new_cf = remap[self.corner_frame[keep_c]]
        order = np.argsort(new_cf, kind="stable")
        keep_p = remap[self.pose_frame] >= 0
        return ModelData(
            setup=self.setup,
            meas_R=self.meas_R[frames],
            meas_t=self.meas_t[frames],
            corner_frame=new_cf[order],
            corner_obj=self.corner_obj[keep_c][order],
            corner_uv=self.corner_uv[keep_c][order],
            pose_frame=remap[self.pose_frame[keep_p]],
            pose_R=self.pose_R[keep_p],
            pose_t=self.pose_t[keep_p],
            camera=self.camera,
            kin=None if self.kin is None else self.kin.subset(frames),
            priors=self.priors,
            target_scale_std=self.target_scale_std,
        )


def build_data(
    setup: Setup,
    base_T_flange: Sequence[Pose],
    observations: Sequence[Detection | Pose],
    camera: CameraModel,
    kin: KinematicData | None = None,
) -> ModelData:
    """Pack poses and observations into the model's arrays (and the joints, if given).

    Raises:
        InvalidInputError: If the lengths differ or an observation has the wrong type.
    """
    require_equal_lengths(base_T_flange, observations, other_name="observations")
    meas_R = np.array([p.rotation for p in base_T_flange], dtype=np.float64).reshape(-1, 3, 3)
    meas_t = np.array([p.translation for p in base_T_flange], dtype=np.float64).reshape(-1, 3)
    cf: list[IntArray] = []
    obj: list[FloatArray] = []
    uv: list[FloatArray] = []
    pf: list[int] = []
    pr: list[FloatArray] = []
    pt: list[FloatArray] = []
    for index, (pose, obs) in enumerate(zip(base_T_flange, observations, strict=True)):
        if not isinstance(pose, Pose):
            msg = f"base_T_flange[{index}]: expected a Pose, got {type(pose).__name__}"
            raise InvalidInputError(msg)
        if isinstance(obs, Detection):
            if len(obs) == 0:
                continue
            cf.append(np.full(len(obs), index, dtype=np.int64))
            obj.append(np.asarray(obs.object_points))
            uv.append(np.asarray(obs.pixels))
        elif isinstance(obs, Pose):
            pf.append(index)
            pr.append(np.asarray(obs.rotation))
            pt.append(np.asarray(obs.translation))
        else:
            msg = (
                f"observations[{index}]: expected a Detection (corners) or a Pose "
                f"(camera_T_target), got {type(obs).__name__}"
            )
            raise InvalidInputError(msg)
    return ModelData(
        setup=setup,
        meas_R=meas_R,
        meas_t=meas_t,
        corner_frame=np.concatenate(cf) if cf else np.zeros(0, dtype=np.int64),
        corner_obj=np.concatenate(obj) if obj else np.zeros((0, 3)),
        corner_uv=np.concatenate(uv) if uv else np.zeros((0, 2)),
        pose_frame=np.asarray(pf, dtype=np.int64),
        pose_R=np.asarray(pr, dtype=np.float64).reshape(-1, 3, 3),
        pose_t=np.asarray(pt, dtype=np.float64).reshape(-1, 3),
        camera=camera,
        kin=kin,
    )


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class ModelState:
    """Current estimate: mount X, target pose Y, robot corrections, optional intrinsics.

    Attributes:
        x_R, x_t: Rotation (3, 3) and translation (3,) of X.
        y_R, y_t: Rotation (3, 3) and translation (3,) of Y.
        delta: Robot corrections (rotation rad, translation m), (n, 6).
        intrinsics: fx, fy, cx, cy, k1, k2, p1, p2, k3 when refined, else None.
        kin_free: Entries of the full kinematic correction vector that are estimated
            (`handeye.kinematics.corrections`); empty: none.
        kin: Their values (rad, m), (len(kin_free),).
        target_scale: The target's size over its nominal size when estimated (the corners'
            target-frame positions are multiplied by it), else None (the nominal size).
    """

    x_R: FloatArray
    x_t: FloatArray
    y_R: FloatArray
    y_t: FloatArray
    delta: FloatArray
    intrinsics: FloatArray | None = None
    kin_free: tuple[int, ...] = ()
    kin: FloatArray = field(default_factory=lambda: np.zeros(0))
    target_scale: float | None = None

    @classmethod
    def from_poses(
        cls, mount: Pose, target_pose: Pose, n_frames: int, intrinsics: FloatArray | None = None
    ) -> ModelState:
        """Start from poses with zero robot corrections."""
        return cls(
            x_R=np.array(mount.rotation),
            x_t=np.array(mount.translation),
            y_R=np.array(target_pose.rotation),
            y_t=np.array(target_pose.translation),
            delta=np.zeros((n_frames, 6)),
            intrinsics=None if intrinsics is None else np.array(intrinsics, dtype=np.float64),
        )

    @property
    def mount(self) -> Pose:
        """X as a Pose."""
        return Pose(self.x_R, self.x_t)

    @property
    def target_pose(self) -> Pose:
        """Y as a Pose."""
        return Pose(self.y_R, self.y_t)

    @property
    def intrinsics_slice(self) -> slice:
        """Where the intrinsics sit among the global parameters (empty when fixed)."""
        return slice(12, 12 if self.intrinsics is None else 12 + N_INTRINSICS)

    @property
    def kin_slice(self) -> slice:
        """Where the kinematic corrections sit among the global parameters (after the rest)."""
        start = self.intrinsics_slice.stop
        return slice(start, start + len(self.kin_free))

    @property
    def scale_slice(self) -> slice:
        """Where the target scale sits among the global parameters (last; empty when fixed)."""
        start = self.kin_slice.stop
        return slice(start, start + (self.target_scale is not None))

    @property
    def n_global(self) -> int:
        """Number of global parameters: 12, + 9 with intrinsics, + kinematic entries, + scale."""
        return int(self.scale_slice.stop)

    def full_kin(self, n_joints: int) -> FloatArray:
        """The full kinematic correction vector (4 n_joints,), zero where not estimated."""
        out = np.zeros(4 * n_joints)
        out[list(self.kin_free)] = self.kin
        return out

    def retract(self, step_global: FloatArray, step_local: FloatArray) -> ModelState:
        """Apply a step (global (n_global,), local (n, 6)) on the manifold."""
        g = np.asarray(step_global, dtype=np.float64)
        intr = None if self.intrinsics is None else self.intrinsics + g[self.intrinsics_slice]
        return ModelState(
            x_R=so3_exp(g[0:3]) @ self.x_R,
            x_t=self.x_t + g[3:6],
            y_R=so3_exp(g[6:9]) @ self.y_R,
            y_t=self.y_t + g[9:12],
            delta=self.delta + step_local,
            intrinsics=intr,
            kin_free=self.kin_free,
            kin=self.kin + g[self.kin_slice],
            target_scale=(None if self.target_scale is None else self.target_scale + g[-1]),
        )

    def with_delta(self, delta: FloatArray) -> ModelState:
        """Same poses, other robot corrections."""
        return dataclasses.replace(self, delta=np.array(delta, dtype=np.float64))

    def with_intrinsics(self, intrinsics: FloatArray | None) -> ModelState:
        """Same poses and corrections, intrinsics refined from `intrinsics` (None: fixed)."""
        return dataclasses.replace(self, intrinsics=intrinsics)

    def with_target_scale(self, scale: float | None) -> ModelState:
        """Same poses and corrections, the target's scale estimated from `scale` (None: fixed)."""
        return dataclasses.replace(self, target_scale=None if scale is None else float(scale))

    def with_kinematics(self, free: Sequence[int], full: FloatArray | None = None) -> ModelState:
        """Same poses, the kinematic entries `free` estimated (from `full`, default zero)."""
        idx = list(free)
        values = np.zeros(len(idx)) if full is None else np.asarray(full, dtype=np.float64)[idx]
        return dataclasses.replace(self, kin_free=tuple(idx), kin=values)


def intrinsics_vector(camera: CameraModel) -> FloatArray:
    """fx, fy, cx, cy, k1, k2, p1, p2, k3 of a camera (distortion padded to 5 terms)."""
    d = np.zeros(5)
    d[: min(5, camera.dist.size)] = camera.dist[:5]
    return np.array([camera.fx, camera.fy, camera.cx, camera.cy, *d])


def camera_matrices(data: ModelData, state: ModelState) -> tuple[FloatArray, FloatArray]:
    """K (3, 3) and the distortion vector used for projection in this state."""
    if state.intrinsics is None:
        dist = np.array(data.camera.dist) if data.camera.dist.size else np.zeros(5)
        return np.array(data.camera.K), dist
    fx, fy, cx, cy = state.intrinsics[:4]
    k = np.array([[fx, data.camera.K[0, 1], cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return k, np.array(state.intrinsics[4:])


def camera_of(data: ModelData, state: ModelState) -> CameraModel:
    """The camera model of this state (the given one when intrinsics are fixed)."""
    if state.intrinsics is None:
        return data.camera
    k, dist = camera_matrices(data, state)
    return CameraModel(data.camera.width, data.camera.height, k, dist)


# ---- chain ------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Chain:
    """Per-frame chain quantities and twist Jacobians (module docstring)."""

    c_R: FloatArray  # (n, 3, 3) camera_T_target rotation
    c_t: FloatArray  # (n, 3)
    t_x: FloatArray  # (6, 6) twist Jacobian of X (same for every frame)
    t_y: FloatArray  # (n, 6, 6)
    t_d: FloatArray  # (n, 6, 6)
    t_k: FloatArray  # (n, 6, k) kinematic corrections (k = 0 without)


def measured(
    data: ModelData, state: ModelState, *, jacobian: bool = False
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """The measured flange poses under the state's kinematic corrections (the data's without).

    Returns:
        (rotations (n, 3, 3), translations (n, 3), body twists (n, 6, k) of the free kinematic
        entries with `jacobian` and kinematic corrections, else None).
    """
    if data.kin is None or not state.kin_free:
        return data.meas_R, data.meas_t, None
    full = state.full_kin(data.kin.arm.n_joints)
    return data.kin.poses(full, jacobian=jacobian, free=state.kin_free)


def chain(data: ModelData, state: ModelState, *, jacobian: bool = True) -> Chain:
    """Evaluate `C_i = X^-1 G_i^-1 Y` and (with `jacobian`) its twist Jacobians per frame."""
    m_R, m_t, twists = measured(data, state, jacobian=jacobian)
    e_r = so3_exp(state.delta[:, :3])
    h_R = m_R @ e_r  # true base_T_flange
    h_t = m_t + np.einsum("nij,nj->ni", m_R, state.delta[:, 3:])
    xi_R = state.x_R.T
    xi_t = -xi_R @ state.x_t
    if data.setup is Setup.EYE_IN_HAND:
        ginv_R = np.transpose(h_R, (0, 2, 1))
        ginv_t = -np.einsum("nij,nj->ni", ginv_R, h_t)
    else:
        ginv_R, ginv_t = h_R, h_t
    z_R = xi_R @ ginv_R
    z_t = np.einsum("ij,nj->ni", xi_R, ginv_t) + xi_t
    c_R = z_R @ state.y_R
    c_t = np.einsum("nij,j->ni", z_R, state.y_t) + z_t
    if not jacobian:
        none = np.zeros((0, 6, 6))
        return Chain(
            c_R=c_R, c_t=c_t, t_x=np.zeros((6, 6)), t_y=none, t_d=none, t_k=np.zeros((0, 6, 0))
        )
    t_x = np.zeros((6, 6))
    t_x[:3, :3] = -xi_R
    t_x[3:, 3:] = -xi_R
    n = data.n_frames
    t_y = np.zeros((n, 6, 6))
    t_y[:, :3, :3] = z_R
    t_y[:, 3:, 3:] = z_R
    t_y[:, 3:, :3] = hat(c_t) @ z_R
    d = np.zeros((n, 6, 6))
    d[:, :3, :3] = right_jacobian(state.delta[:, :3])
    d[:, 3:, 3:] = np.transpose(e_r, (0, 2, 1))
    # A body twist of the true flange pose moves the camera by `to_camera` (per frame).
    to_camera = -adjoint(xi_R, xi_t) if data.setup is Setup.EYE_IN_HAND else adjoint(z_R, z_t)
    t_d = to_camera @ d
    if twists is None:
        t_k = np.zeros((n, 6, 0))
    else:
        # A twist of the measured pose M is, after the correction (Exp(d_r), d_t), the body
        # twist Ad((Exp(d_r), d_t)^-1) of the true pose.
        e_rt = np.transpose(e_r, (0, 2, 1))
        through = adjoint(e_rt, -np.einsum("nij,nj->ni", e_rt, state.delta[:, 3:]))
        t_k = to_camera @ through @ twists
    return Chain(c_R=c_R, c_t=c_t, t_x=t_x, t_y=t_y, t_d=t_d, t_k=t_k)


# ---- linearisation ----------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Linearization:
    """Residuals and Jacobians at one state.

    Attributes:
        pix_res: Predicted minus observed pixels, (Nc, 2).
        pix_jg: d pixel / d global parameters, (Nc, 2, ng).
        pix_jl: d pixel / d own frame's correction, (Nc, 2, 6).
        pose_res: Pose residuals (log R_D, t_D), (Np, 6).
        pose_jg: (Np, 6, ng); pose_jl: (Np, 6, 6).
        camera_points: Corners in the camera frame, (Nc, 3).
    """

    pix_res: FloatArray
    pix_jg: FloatArray | None
    pix_jl: FloatArray | None
    pose_res: FloatArray
    pose_jg: FloatArray | None
    pose_jl: FloatArray | None
    camera_points: FloatArray


def project(
    points: FloatArray, k: FloatArray, dist: FloatArray, *, jacobian: bool
) -> tuple[FloatArray, FloatArray | None]:
    """Project camera-frame points; with `jacobian`, also cv2's (Nc, 2, 10 + nd) Jacobian."""
    if points.shape[0] == 0:
        return np.zeros((0, 2)), (np.zeros((0, 2, 10 + dist.size)) if jacobian else None)
    img, jac = cv2.projectPoints(np.ascontiguousarray(points), np.zeros(3), np.zeros(3), k, dist)
    uv = np.asarray(img.reshape(-1, 2), dtype=np.float64)
    if not jacobian:
        return uv, None
    return uv, np.asarray(jac, dtype=np.float64).reshape(points.shape[0], 2, -1)


def linearize(data: ModelData, state: ModelState, *, jacobian: bool = True) -> Linearization:
    """Residuals (and, with `jacobian`, their Jacobians) of all observations at `state`."""
    ch = chain(data, state, jacobian=jacobian)
    ng = state.n_global
    f = data.corner_frame
    obj = data.corner_obj if state.target_scale is None else state.target_scale * data.corner_obj
    rotated = np.einsum("cij,cj->ci", ch.c_R[f], obj)
    p = rotated + ch.c_t[f]
    k, dist = camera_matrices(data, state)
    uv, jac = project(p, k, dist, jacobian=jacobian)
    pix_res = uv - data.corner_uv
    pix_jg = pix_jl = None
    if jacobian and jac is not None:
        du_dp = jac[:, :, 3:6]
        jc = np.empty((len(f), 2, 6))
        # -du_dp @ hat(p), row by row: -(a^T hat(p)) = -(a x p) = p x a.
        a0, a1, a2 = du_dp[:, :, 0], du_dp[:, :, 1], du_dp[:, :, 2]
        p0, p1, p2 = p[:, 0:1], p[:, 1:2], p[:, 2:3]
        jc[:, :, 0] = p1 * a2 - p2 * a1
        jc[:, :, 1] = p2 * a0 - p0 * a2
        jc[:, :, 2] = p0 * a1 - p1 * a0
        jc[:, :, 3:] = du_dp
        pix_jg = np.empty((len(f), 2, ng))
        pix_jg[:, :, :6] = (jc.reshape(-1, 6) @ ch.t_x).reshape(-1, 2, 6)
        pix_jg[:, :, 6:12] = data.frame_apply(jc, ch.t_y)
        if state.intrinsics is not None:
            pix_jg[:, :, state.intrinsics_slice] = jac[:, :, 6 : 6 + N_INTRINSICS]
        if state.kin_free:
            pix_jg[:, :, state.kin_slice] = data.frame_apply(jc, ch.t_k)
        if state.target_scale is not None:
            pix_jg[:, :, -1] = np.einsum("cij,cj->ci", du_dp, rotated) / state.target_scale
        pix_jl = data.frame_apply(jc, ch.t_d)
    # Pose observations.
    pf = data.pose_frame
    if len(pf) == 0:
        empty_jac = np.zeros((0, 6, ng)) if jacobian else None
        return Linearization(
            pix_res=pix_res,
            pix_jg=pix_jg,
            pix_jl=pix_jl,
            pose_res=np.zeros((0, 6)),
            pose_jg=empty_jac,
            pose_jl=np.zeros((0, 6, 6)) if jacobian else None,
            camera_points=p,
        )
    r_d = np.transpose(data.pose_R, (0, 2, 1)) @ ch.c_R[pf]
    t_d = np.einsum("nji,nj->ni", data.pose_R, ch.c_t[pf] - data.pose_t)
    e_r = so3_log(r_d)
    pose_res = np.concatenate([e_r, t_d], axis=1)
    pose_jg = pose_jl = None
    if jacobian:
        m = np.zeros((len(pf), 6, 6))
        m[:, :3, :3] = right_jacobian_inv(e_r)
        m[:, 3:, 3:] = r_d
        ci_R = np.transpose(ch.c_R[pf], (0, 2, 1))
        ci_t = -np.einsum("nij,nj->ni", ci_R, ch.c_t[pf])
        je = m @ adjoint(ci_R, ci_t)
        pose_jg = np.zeros((len(pf), 6, ng))
        pose_jg[:, :, :6] = je @ ch.t_x
        pose_jg[:, :, 6:12] = je @ ch.t_y[pf]
        if state.kin_free:
            pose_jg[:, :, state.kin_slice] = je @ ch.t_k[pf]
        pose_jl = je @ ch.t_d[pf]
    return Linearization(
        pix_res=pix_res,
        pix_jg=pix_jg,
        pix_jl=pix_jl,
        pose_res=pose_res,
        pose_jg=pose_jg,
        pose_jl=pose_jl,
        camera_points=p,
    )


def predicted_pixels(
    setup: Setup,
    mount: Pose,
    target_pose: Pose,
    base_T_flange: Pose,
    camera: CameraModel,
    object_points: FloatArray,
) -> FloatArray:
    """Pixels of target points seen through the chain at a measured robot pose, (N, 2)."""
    camera_T_target = camera_T_target_from_chain(setup, mount, target_pose, base_T_flange)
    return camera.project_target(camera_T_target, object_points)


def corrections_from_poses(
    data: ModelData, state: ModelState, frames: IntArray, c_R: FloatArray, c_t: FloatArray
) -> FloatArray:
    """Robot corrections that make frames' chains reproduce given `camera_T_target` exactly.

    Solves `C_i = X^-1 G_i^-1 Y` for the true flange pose and expresses it as `d_i`, (k, 6).
    """
    # base_T_flange_true: eye-in-hand G = Y C^-1 X^-1, eye-to-hand G^-1 = X C Y^-1 = base_T_flange.
    ci_R = np.transpose(c_R, (0, 2, 1))
    ci_t = -np.einsum("nij,nj->ni", ci_R, c_t)
    if data.setup is Setup.EYE_IN_HAND:
        # G = Y C^-1 X^-1
        a_R = state.y_R @ ci_R
        a_t = np.einsum("ij,nj->ni", state.y_R, ci_t) + state.y_t
        xi_R = state.x_R.T
        xi_t = -xi_R @ state.x_t
        h_R = a_R @ xi_R
        h_t = np.einsum("nij,j->ni", a_R, xi_t) + a_t
    else:
        # H = X C Y^-1
        yi_R = state.y_R.T
        yi_t = -yi_R @ state.y_t
        a_R = state.x_R @ c_R
        a_t = np.einsum("ij,nj->ni", state.x_R, c_t) + state.x_t
        h_R = a_R @ yi_R
        h_t = np.einsum("nij,j->ni", a_R, yi_t) + a_t
    meas_R, meas_t, _ = measured(data, state)
    m_R = meas_R[frames]
    m_t = meas_t[frames]
    rel_R = np.transpose(m_R, (0, 2, 1)) @ h_R
    d_t = np.einsum("nji,nj->ni", m_R, h_t - m_t)
    return np.concatenate([so3_log(rel_R), d_t], axis=1)


__all__ = [
    "N_INTRINSICS",
    "Chain",
    "KinematicData",
    "Linearization",
    "ModelData",
    "ModelState",
    "build_data",
    "camera_matrices",
    "camera_of",
    "chain",
    "corrections_from_poses",
    "intrinsics_vector",
    "kinematic_data",
    "linearize",
    "measured",
    "predicted_pixels",
    "project",
]
