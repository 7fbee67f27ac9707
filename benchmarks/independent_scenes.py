"""Two independent generators of corner-level hand-eye data sets (benchmark scenes).

Run: OPENBLAS_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/independent_scenes.py
     [--seeds N] [--first-seed S0] [--generator G] [--setup S] [--keep DIR]
Self-check: writes a clean scene of every (generator, setup, seed), solves it with
`handeye solve FOLDER --json` (a subprocess) and prints the mount error against the reported
std (norms; max_z = largest per-axis |error| / std; mahal = Mahalanobis distance under the
reported covariance, about 2.4 typical for 6 parameters; phys_z = max_z against the physical
mount, which differs from the truth only for "arm") and the verdict; "ok" means no FAIL and
max_z < 4.

Written without reading or importing handeye's own simulator (`handeye.sim`) or its doctor, so
that the doctor's diagnoses can be checked on data they were not tuned on. Generation uses only
numpy, scipy and cv2.projectPoints; `handeye` is used only by the self-check (the CLI).

API:
    scene(generator, seed, setup) -> dict   a clean `handeye.dataset/1` document
                                            (robot=True, "arm": with DH table and joints_rad)
    truth(generator, seed, setup) -> dict   the ground truth (mount, target pose, ...), SI units
    write(folder, doc)                      writes folder/dataset.json
    low_level_stats(doc) -> dict            n_frames, corners per frame, travel span, max tilt
    GENERATORS = ("sphere", "arm"); setup in {"eye_in_hand", "eye_to_hand"} (hyphens accepted)

Conventions (docs/formats.md): `a_T_b` is the pose of frame b in frame a, 4x4 row lists in
metres; the camera frame is OpenCV's (x right, y down, z forward); the chessboard target frame
has its origin at inner corner 0, x along the columns, y along the rows, z into the board (away
from a camera that sees its front); corner id k sits at (k mod cols, k div cols) * square.
Eye-in-hand: the mount is flange_T_camera and the target pose base_T_target; eye-to-hand: the
mount is base_T_camera and the target pose flange_T_target.

"sphere": per frame a relative view camera_T_target drawn on a spherical cap around the board
(distance 0.3-0.9 m, tilt from the line of sight up to a per-scene maximum of 20-45 deg, any
roll about the board normal, the board anywhere in the central part of the image); robot poses
follow from the views through the true mount and target pose; iid robot noise (0.05-0.3 mm,
0.01-0.05 deg per axis) and pixel noise (0.1-0.5 px); random camera (640x480 .. 1920x1200,
fx 500-1600 px, k1 in [-0.3, 0.1] where the lens stays monotonic) and board (5..11 x 4..8
inner corners, 15-40 mm squares).

"arm": a 6-axis industrial arm of its own standard-DH table (about 0.95 m reach, spherical
wrist); a home configuration from numerical IK (camera over the board eye-in-hand, the board
presented to a fixed camera eye-to-hand), frames from uniform joint offsets around it, kept
where at least 80 % of the board is in the image and in front of the camera. The 'real' arm has
its DH parameters perturbed (0.1-0.3 mm, 0.01-0.03 deg) while the data set reports the nominal
FK of joint readings with iid encoder noise; pixel noise 0.2-0.8 px; 1280x1024 wide lens
(fx 400-900 px, k1 -0.2..-0.05, small k2). Seeds with seed % 4 == 3 are low-motion (at most
about 10 deg of rotation, about 5 cm of travel).

The arm's truth: near its sampled joints the real arm is the nominal one with a fixed transform
on the base side and one on the flange side, indistinguishable from a different mount and
target pose. `truth()["mount"]` / `["target"]` are therefore the *effective* ones (fitted to
the noise-free views through the nominal FK: what a perfect solver without kinematic
calibration converges to); `mount_physical` / `target_physical` are those on the real arm
(the reference when a solve calibrates the DH table, `scene(..., robot=True)`), and
`mount_effective_shift` is how far apart they are. For "sphere" there is no such difference.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

GENERATORS = ("sphere", "arm")
SETUPS = ("eye_in_hand", "eye_to_hand")
FORMAT = "handeye.dataset/1"

# ---------------------------------------------------------------------------------------------
# small geometry helpers


def _pose(R: np.ndarray | None = None, t: Any = None) -> np.ndarray:
    out = np.eye(4)
    if R is not None:
        out[:3, :3] = R
    if t is not None:
        out[:3, 3] = np.asarray(t, float)
    return out


def _inv(T: np.ndarray) -> np.ndarray:
    R, t = T[:3, :3], T[:3, 3]
    return _pose(R.T, -R.T @ t)


def _rot(rotvec: Any) -> np.ndarray:
    return Rotation.from_rotvec(np.asarray(rotvec, float)).as_matrix()


def _rotvec(R: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(R).as_rotvec()


def _angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(_rotvec(R))))


def _unit(v: Any) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _perp_basis(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing z to a right-handed frame (x, y, z)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = _unit(np.cross(helper, z))
    return x, np.cross(z, x)


def _frame_from_z(z: np.ndarray, roll: float) -> np.ndarray:
    """A rotation whose third column is z, rolled by `roll` about it."""
    z = _unit(z)
    x, y = _perp_basis(z)
    c, s = np.cos(roll), np.sin(roll)
    return np.column_stack([c * x + s * y, -s * x + c * y, z])


def _look_at(eye: np.ndarray, target: np.ndarray, roll: float, up: Any = (0, 0, 1)) -> np.ndarray:
    """Camera rotation (OpenCV axes) at `eye` looking at `target`, image 'down' along -up."""
    z = _unit(np.asarray(target, float) - np.asarray(eye, float))
    down = -np.asarray(up, float)
    y = down - (down @ z) * z
    if np.linalg.norm(y) < 1e-6:
        _, y = _perp_basis(z)
    y = _unit(y)
    x = np.cross(y, z)
    R0 = np.column_stack([x, y, z])
    return R0 @ _rot([0.0, 0.0, roll])


def _tilt_axis(direction: np.ndarray, tilt: float, azimuth: float) -> np.ndarray:
    """`direction` turned by `tilt` towards a direction at `azimuth` about it."""
    d = _unit(direction)
    x, y = _perp_basis(d)
    axis = np.cos(azimuth) * x + np.sin(azimuth) * y
    return _rot(axis * tilt) @ d


def _rows(T: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.asarray(T)]


def _rng(generator: str, seed: int, setup: str) -> np.random.Generator:
    key = f"handeye-independent-scenes|{generator}|{int(seed)}|{setup}".encode()
    return np.random.default_rng(int.from_bytes(hashlib.sha256(key).digest()[:8], "little"))


def _setup_key(setup: str) -> str:
    key = setup.replace("-", "_").lower()
    if key not in SETUPS:
        msg = f"setup: expected one of {SETUPS}, got {setup!r}"
        raise ValueError(msg)
    return key


# ---------------------------------------------------------------------------------------------
# camera, board and projection


class _Lens:
    """Intrinsics plus the largest undistorted radius that still maps monotonically into view."""

    def __init__(self, width: int, height: int, K: np.ndarray, dist: np.ndarray) -> None:
        self.width, self.height = int(width), int(height)
        self.K = np.asarray(K, float)
        self.dist = np.asarray(dist, float)
        self.ru_limit = self._radius_limit()

    def _image_radius(self) -> float:
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        corners = np.array([[0, 0], [self.width, 0], [0, self.height], [self.width, self.height]])
        return float(np.max(np.hypot((corners[:, 0] - cx) / fx, (corners[:, 1] - cy) / fy)))

    def _radial(self, ru: np.ndarray) -> np.ndarray:
        k = np.zeros(3)
        d = self.dist
        k[0] = d[0] if len(d) > 0 else 0.0
        k[1] = d[1] if len(d) > 1 else 0.0
        k[2] = d[4] if len(d) > 4 else 0.0
        r2 = ru * ru
        return ru * (1 + k[0] * r2 + k[1] * r2 * r2 + k[2] * r2 * r2 * r2)

    def _radius_limit(self) -> float | None:
        """Undistorted radius of 1.1 x the image corner radius, None if the lens folds first."""
        ru = np.linspace(0.0, 6.0, 60001)
        rd = self._radial(ru)
        falling = np.nonzero(np.diff(rd) <= 0)[0]
        end = falling[0] if len(falling) else len(ru) - 1
        need = 1.25 * self._image_radius()
        if rd[end] < need:
            return None
        return float(ru[np.searchsorted(rd[: end + 1], 1.1 * self._image_radius())])

    @property
    def ok(self) -> bool:
        return self.ru_limit is not None

    def block(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "K": _rows(self.K),
            "dist": [float(v) for v in self.dist],
        }


def _board_points(cols: int, rows: int, square: float) -> np.ndarray:
    k = np.arange(cols * rows)
    return np.column_stack([(k % cols) * square, (k // cols) * square, np.zeros(len(k))])


def _observe(
    lens: _Lens, camera_T_target: np.ndarray, points: np.ndarray, margin_px: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Noise-free pixels of the board corners, a visibility mask and the camera-frame points."""
    R, t = camera_T_target[:3, :3], camera_T_target[:3, 3]
    pc = points @ R.T + t
    in_front = pc[:, 2] > 0.02
    ru = np.full(len(pc), np.inf)
    ru[in_front] = np.hypot(pc[in_front, 0], pc[in_front, 1]) / pc[in_front, 2]
    rvec, _ = cv2.Rodrigues(R)
    pix, _ = cv2.projectPoints(points.reshape(-1, 1, 3), rvec, t.reshape(3, 1), lens.K, lens.dist)
    pix = pix.reshape(-1, 2)
    inside = (
        (pix[:, 0] >= margin_px)
        & (pix[:, 0] <= lens.width - 1 - margin_px)
        & (pix[:, 1] >= margin_px)
        & (pix[:, 1] <= lens.height - 1 - margin_px)
    )
    visible = in_front & (ru < lens.ru_limit) & inside & np.all(np.isfinite(pix), axis=1)
    return pix, visible, pc


def _facing(camera_T_target: np.ndarray) -> tuple[bool, float]:
    """Whether the camera sees the board's front, and the view tilt (deg) from its normal."""
    target_T_camera = _inv(camera_T_target)
    cam = target_T_camera[:3, 3]
    normal_towards_camera = np.array([0.0, 0.0, -1.0])
    cos = float(normal_towards_camera @ _unit(cam))
    return cos > 0.0, float(np.degrees(np.arccos(np.clip(cos, -1, 1))))


def _frame_corners(
    rng: np.random.Generator, pix: np.ndarray, visible: np.ndarray, sigma_px: float
) -> dict:
    ids = np.nonzero(visible)[0]
    noisy = pix[ids] + rng.normal(0.0, sigma_px, size=(len(ids), 2))
    return {"ids": [int(i) for i in ids], "pixels": [[float(u), float(v)] for u, v in noisy]}


def _target_block(cols: int, rows: int, square: float) -> dict:
    return {
        "type": "chessboard",
        "inner_corners": [int(cols), int(rows)],
        "square_size_m": float(square),
    }


# ---------------------------------------------------------------------------------------------
# plausible mounts


def _eye_in_hand_mount(rng: np.random.Generator) -> np.ndarray:
    """flange_T_camera: 3-15 cm from the flange, looking roughly along the flange z axis."""
    while True:
        lateral = rng.uniform(0.02, 0.11)
        phi = rng.uniform(-np.pi, np.pi)
        t = np.array([lateral * np.cos(phi), lateral * np.sin(phi), rng.uniform(-0.01, 0.10)])
        if 0.03 <= np.linalg.norm(t) <= 0.15:
            break
    z = _tilt_axis(
        np.array([0.0, 0.0, 1.0]), np.radians(rng.uniform(0, 25)), rng.uniform(-np.pi, np.pi)
    )
    return _pose(_frame_from_z(z, rng.uniform(-np.pi, np.pi)), t)


def _eye_to_hand_target(
    rng: np.random.Generator, cols: int, rows: int, square: float
) -> np.ndarray:
    """flange_T_target: the board's centre 5-20 cm out along the flange axis, its front outward."""
    centre_in_board = np.array([(cols - 1) * square / 2, (rows - 1) * square / 2, 0.0])
    offset = rng.uniform(0.05, 0.20)
    t_centre = np.array([rng.normal(0, 0.01), rng.normal(0, 0.01), offset])
    z_board = _tilt_axis(
        np.array([0.0, 0.0, -1.0]), np.radians(rng.uniform(0, 10)), rng.uniform(-np.pi, np.pi)
    )
    R = _frame_from_z(z_board, rng.uniform(-np.pi, np.pi))
    return _pose(R, t_centre - R @ centre_in_board)


def _fixed_camera(
    rng: np.random.Generator, centre: np.ndarray, distance: float
) -> np.ndarray | None:
    """base_T_camera looking at `centre` from `distance`, 0.8-2 m from the base, None if not."""
    for _ in range(200):
        azimuth = np.arctan2(centre[1], centre[0]) + rng.uniform(-np.radians(50), np.radians(50))
        elevation = rng.uniform(np.radians(10), np.radians(50))
        u = np.array(
            [
                np.cos(elevation) * np.cos(azimuth),
                np.cos(elevation) * np.sin(azimuth),
                np.sin(elevation),
            ]
        )
        eye = centre + distance * u
        if 0.8 <= np.linalg.norm(eye) <= 2.0:
            return _pose(_look_at(eye, centre, rng.uniform(-np.radians(25), np.radians(25))), eye)
    return None


# ---------------------------------------------------------------------------------------------
# generator "sphere"

_SPHERE_SIZES = (
    (640, 480),
    (800, 600),
    (1024, 768),
    (1280, 720),
    (1280, 960),
    (1280, 1024),
    (1440, 1080),
    (1600, 1200),
    (1920, 1080),
    (1920, 1200),
)


def _sphere_lens(rng: np.random.Generator) -> _Lens:
    k1 = rng.uniform(-0.3, 0.1)
    for attempt in range(400):
        if attempt and attempt % 50 == 0:
            k1 *= 0.7  # this k1 folds inside every camera tried: a milder lens
        w, h = _SPHERE_SIZES[rng.integers(len(_SPHERE_SIZES))]
        lo = max(500.0, (w / 2) / np.tan(np.radians(40)))  # at most 80 deg horizontal view
        hi = min(1600.0, (w / 2) / np.tan(np.radians(20)))  # at least 40 deg
        if lo > hi:
            continue
        fx = rng.uniform(lo, hi)
        fy = fx * (1 + rng.uniform(-0.003, 0.003))
        cx = (w - 1) / 2 + rng.normal(0, 0.01 * w)
        cy = (h - 1) / 2 + rng.normal(0, 0.01 * h)
        lens = _Lens(
            w, h, np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), np.array([k1, 0, 0, 0, 0.0])
        )
        if lens.ok:
            return lens
    msg = "sphere: no plausible lens found"
    raise RuntimeError(msg)


def _build_sphere(seed: int, setup: str) -> tuple[dict, dict]:
    rng = _rng("sphere", seed, setup)
    lens = _sphere_lens(rng)
    short_side = min(lens.width, lens.height)
    f = lens.K[0, 0]
    for _ in range(1000):  # a board the camera can see whole between 0.3 and 0.9 m
        cols, rows = int(rng.integers(5, 12)), int(rng.integers(4, 9))
        square = float(rng.uniform(0.015, 0.040))
        diag = np.hypot(cols + 1, rows + 1) * square
        d_lo = max(0.30, diag * f / (0.85 * short_side))
        d_hi = min(0.90, diag * f / (0.22 * short_side))
        if d_hi - d_lo >= 0.12:
            break
    else:
        msg = "sphere: no board fits this camera"
        raise RuntimeError(msg)
    points = _board_points(cols, rows, square)
    centre = np.array([(cols - 1) * square / 2, (rows - 1) * square / 2, 0.0])
    max_tilt = np.radians(rng.uniform(20, 45))
    n_frames = int(rng.integers(12, 36))
    sigma_px = float(rng.uniform(0.1, 0.5))
    sigma_mm = float(rng.uniform(0.05, 0.3))
    sigma_deg = float(rng.uniform(0.01, 0.05))
    margin = float(rng.uniform(4, 12))

    if setup == "eye_in_hand":
        mount = _eye_in_hand_mount(rng)  # flange_T_camera
        board_centre = np.array(
            [rng.uniform(0.35, 0.70), rng.uniform(-0.30, 0.30), rng.uniform(-0.05, 0.15)]
        )
        R = _rot([0, 0, rng.uniform(-np.pi, np.pi)]) @ _rot(
            [np.pi, 0, 0]
        )  # face up, z into the table
        target = _pose(R, board_centre - R @ centre)  # base_T_target
    else:
        target = _eye_to_hand_target(rng, cols, rows, square)  # flange_T_target
        mount = None
        while mount is None:
            a, rho = rng.uniform(-0.8, 0.8), rng.uniform(0.35, 0.65)
            workspace = np.array([rho * np.cos(a), rho * np.sin(a), rng.uniform(0.15, 0.55)])
            mount = _fixed_camera(rng, workspace, (d_lo + d_hi) / 2)  # base_T_camera

    fx, fy, cx, cy = lens.K[0, 0], lens.K[1, 1], lens.K[0, 2], lens.K[1, 2]
    frames, true_flanges = [], []
    for _ in range(4000):
        if len(frames) == n_frames:
            break
        # the board centre on a ray through the central part of the image
        u = cx + rng.uniform(-0.3, 0.3) * lens.width
        v = cy + rng.uniform(-0.3, 0.3) * lens.height
        ray = _unit([(u - cx) / fx, (v - cy) / fy, 1.0])
        distance = rng.uniform(d_lo, d_hi)
        # camera on a spherical cap around the board: the board normal (z, away from the
        # camera) tilted from the line of sight, area-uniform up to max_tilt, any roll
        tilt = max_tilt * np.sqrt(rng.uniform())
        normal = _tilt_axis(ray, tilt, rng.uniform(-np.pi, np.pi))
        R = _frame_from_z(normal, rng.uniform(-np.pi, np.pi))
        camera_T_target = _pose(R, distance * ray - R @ centre)
        pix, visible, _ = _observe(lens, camera_T_target, points, margin)
        if visible.sum() < 0.5 * len(points) or visible.sum() < 6:
            continue
        if setup == "eye_in_hand":
            base_T_flange = target @ _inv(camera_T_target) @ _inv(mount)
        else:
            base_T_flange = mount @ camera_T_target @ _inv(target)
        noise = _pose(
            _rot(rng.normal(0, np.radians(sigma_deg), 3)), rng.normal(0, sigma_mm / 1000, 3)
        )
        reported = base_T_flange @ noise
        frames.append(
            {
                "name": f"{len(frames):03d}",
                "base_T_flange": _rows(reported),
                "corners": _frame_corners(rng, pix, visible, sigma_px),
            }
        )
        true_flanges.append(_rows(base_T_flange))

    doc = _document(
        setup, lens, cols, rows, square, frames, {"generator": "sphere", "seed": int(seed)}
    )
    tru = _truth_block("sphere", seed, setup, mount, target, lens, cols, rows, square)
    tru.update(
        {
            "noise": {"pixel_px": sigma_px, "robot_mm": sigma_mm, "robot_deg": sigma_deg},
            "max_tilt_deg": float(np.degrees(max_tilt)),
            "distance_range_m": [float(d_lo), float(d_hi)],
            "edge_margin_px": margin,
            "base_T_flange_true": true_flanges,
            "low_motion": False,
        }
    )
    return doc, tru


# ---------------------------------------------------------------------------------------------
# generator "arm": an industrial-looking 6-axis arm of our own (standard DH)

# rows: a_m, alpha_rad, d_m, theta_offset_rad
ARM_DH = np.array(
    [
        [0.080, -np.pi / 2, 0.415, 0.0],
        [0.430, 0.0, 0.0, -np.pi / 2],
        [0.035, -np.pi / 2, 0.0, 0.0],
        [0.0, np.pi / 2, 0.420, 0.0],
        [0.0, -np.pi / 2, 0.0, 0.0],
        [0.0, 0.0, 0.090, 0.0],
    ]
)
# which DH entries the 'real' arm perturbs: the first joint's d and theta offset and every entry
# of the last one are constant transforms of the base or flange frame (they define those frames),
# so they stay nominal and the true mount is well defined
_PERTURBED = np.ones_like(ARM_DH, dtype=bool)
_PERTURBED[0, 2] = _PERTURBED[0, 3] = False
_PERTURBED[5, :] = False
_LENGTH_COLS = (0, 2)


def arm_fk(q: Any, dh: np.ndarray = ARM_DH) -> np.ndarray:
    """base_T_flange of the arm for joints q (rad), standard DH."""
    T = np.eye(4)
    for (a, alpha, d, off), qi in zip(dh, np.asarray(q, float), strict=False):
        th = qi + off
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(alpha), np.sin(alpha)
        T = T @ np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0.0, sa, ca, d],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    return T


def _arm_ik(goal: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    """Joints reaching `goal` (elbow up, wrist away from its singularity), None if unreachable."""

    def residual(q: np.ndarray) -> np.ndarray:
        T = arm_fk(q)
        return np.concatenate([T[:3, 3] - goal[:3, 3], 0.3 * _rotvec(T[:3, :3] @ goal[:3, :3].T)])

    base = np.arctan2(goal[1, 3], goal[0, 3])
    best, best_cost = None, np.inf
    starts = [
        np.array([base, -0.3, 0.2, 0.0, 1.0, 0.0]),
        np.array([base, -0.5, 0.5, 0.0, -1.0, 0.0]),
    ]
    starts += [np.array([base, -0.4, 0.3, 0, 0, 0]) + rng.uniform(-1.5, 1.5, 6) for _ in range(10)]
    for q0 in starts:
        sol = least_squares(residual, q0, xtol=1e-14, ftol=1e-14, gtol=1e-14)
        if np.max(np.abs(sol.fun)) > 1e-9:
            continue
        q = (sol.x + np.pi) % (2 * np.pi) - np.pi
        if abs(np.sin(q[4])) < 0.25 or q[1] > 0.6 or q[1] < -1.8:
            continue
        cost = np.sum(q[:3] ** 2) + 0.3 * np.sum(q[3:] ** 2)
        if cost < best_cost:
            best, best_cost = q, cost
    return best


def _arm_lens(rng: np.random.Generator) -> _Lens:
    w, h = 1280, 1024
    for _ in range(500):
        fx = rng.uniform(400, 900)
        fy = fx * (1 + rng.uniform(-0.002, 0.002))
        cx = (w - 1) / 2 + rng.normal(0, 6)
        cy = (h - 1) / 2 + rng.normal(0, 6)
        dist = np.array(
            [
                rng.uniform(-0.2, -0.05),
                rng.uniform(-0.005, 0.03),
                rng.normal(0, 2e-4),
                rng.normal(0, 2e-4),
                0.0,
            ]
        )
        lens = _Lens(w, h, np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), dist)
        if lens.ok:
            return lens
    msg = "arm: no plausible lens found"
    raise RuntimeError(msg)


_ARM_BOARDS = (
    (9, 6, 0.025),
    (8, 6, 0.030),
    (10, 7, 0.022),
    (11, 8, 0.030),
    (7, 5, 0.040),
    (9, 7, 0.028),
    (12, 9, 0.020),
    (8, 5, 0.035),
)


def _build_arm(seed: int, setup: str) -> tuple[dict, dict]:
    rng = _rng("arm", seed, setup)
    low_motion = seed % 4 == 3
    lens = _arm_lens(rng)
    cols, rows, square = _ARM_BOARDS[rng.integers(len(_ARM_BOARDS))]
    points = _board_points(cols, rows, square)
    centre = np.array([(cols - 1) * square / 2, (rows - 1) * square / 2, 0.0])
    width_m = (cols + 1) * square
    f = lens.K[0, 0]
    n_frames = int(rng.integers(10, 31))
    sigma_px = float(rng.uniform(0.2, 0.8))
    sigma_joint_deg = float(rng.uniform(0.004, 0.012))  # encoder noise, iid per joint
    dh_len_mm = float(rng.uniform(0.1, 0.3))
    dh_ang_deg = float(rng.uniform(0.01, 0.03))
    margin = 10.0

    # the 'real' arm: nominal DH plus a fixed perturbation
    scale = np.zeros_like(ARM_DH)
    scale[:, list(_LENGTH_COLS)] = dh_len_mm / 1000
    scale[:, [1, 3]] = np.radians(dh_ang_deg)
    dh_real = ARM_DH + rng.normal(0, 1, ARM_DH.shape) * scale * _PERTURBED

    for _ in range(200):  # a home configuration the arm reaches
        distance = float(np.clip(width_m * f / (rng.uniform(0.35, 0.6) * lens.width), 0.25, 0.9))
        if setup == "eye_in_hand":
            mount = _eye_in_hand_mount(rng)  # flange_T_camera
            board_centre = np.array(
                [rng.uniform(0.45, 0.65), rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.10)]
            )
            R = _rot([0, 0, rng.uniform(-np.pi, np.pi)]) @ _rot([np.pi, 0, 0])
            target = _pose(R, board_centre - R @ centre)  # base_T_target
            up = _tilt_axis(
                np.array([0.0, 0.0, 1.0]),
                np.radians(rng.uniform(0, 15)),
                rng.uniform(-np.pi, np.pi),
            )
            eye = board_centre + distance * up
            camera = _pose(
                _look_at(eye, board_centre, rng.uniform(-np.pi, np.pi), up=(1, 0, 0)), eye
            )
            home_flange = camera @ _inv(mount)
        else:
            target = _eye_to_hand_target(rng, cols, rows, square)  # flange_T_target
            a = rng.uniform(-0.7, 0.7)
            rho = rng.uniform(0.45, 0.65)
            board_centre = np.array([rho * np.cos(a), rho * np.sin(a), rng.uniform(0.25, 0.6)])
            mount = _fixed_camera(rng, board_centre, distance)  # base_T_camera
            if mount is None:
                continue
            towards = _unit(board_centre - mount[:3, 3])
            z = _tilt_axis(towards, np.radians(rng.uniform(0, 15)), rng.uniform(-np.pi, np.pi))
            R = _frame_from_z(z, rng.uniform(-np.pi, np.pi))
            home_flange = _pose(R, board_centre - R @ centre) @ _inv(target)
        q_home = _arm_ik(home_flange, rng)
        if q_home is not None:
            break
    else:
        msg = "arm: no reachable home configuration"
        raise RuntimeError(msg)

    if low_motion:
        span = np.radians([2.5, 2.0, 2.0, 6.0, 6.0, 8.0])
        max_rot_deg, max_move_m = 7.0, 0.035
    else:
        span = np.radians([12.0, 9.0, 9.0, 25.0, 22.0, 45.0])
        max_rot_deg, max_move_m = 180.0, 1.0
    home_true = arm_fk(q_home, dh_real)

    frames, truth_q, true_flanges, views = [], [], [], []
    for _ in range(6000):
        if len(frames) == n_frames:
            break
        q = q_home + rng.uniform(-1, 1, 6) * span
        flange_true = arm_fk(q, dh_real)
        delta = _inv(home_true) @ flange_true
        if (
            _angle_deg(delta[:3, :3]) > max_rot_deg
            or np.linalg.norm(flange_true[:3, 3] - home_true[:3, 3]) > max_move_m
        ):
            continue
        if setup == "eye_in_hand":
            camera_T_target = _inv(flange_true @ mount) @ target
        else:
            camera_T_target = _inv(mount) @ flange_true @ target
        front, view_tilt = _facing(camera_T_target)
        if not front or view_tilt > 65:
            continue
        pix, visible, pc = _observe(lens, camera_T_target, points, margin)
        if np.any(pc[:, 2] < 0.05) or visible.sum() < 0.8 * len(points):
            continue
        q_read = q + rng.normal(0, np.radians(sigma_joint_deg), 6)
        reported = arm_fk(q_read, ARM_DH)  # the controller's nominal kinematics
        frames.append(
            {
                "name": f"{len(frames):03d}",
                "base_T_flange": _rows(reported),
                "corners": _frame_corners(rng, pix, visible, sigma_px),
                "meta": {"joints_rad": [float(v) for v in q_read]},
            }
        )
        truth_q.append(q)
        true_flanges.append(_rows(flange_true))
        views.append((camera_T_target, visible))

    mount_eff, target_eff, systematic_px = _effective_mount(
        setup, mount, target, truth_q, views, points, f
    )

    meta = {
        "generator": "arm",
        "seed": int(seed),
        "low_motion": bool(low_motion),
        "arm_dh_nominal": _rows(ARM_DH),
        "arm_dh_convention": "standard",
    }
    doc = _document(setup, lens, cols, rows, square, frames, meta)
    tru = _truth_block("arm", seed, setup, mount_eff, target_eff, lens, cols, rows, square)
    d_mount = _inv(mount) @ mount_eff if setup == "eye_in_hand" else mount_eff @ _inv(mount)
    tru.update(
        {
            "mount_physical": _rows(mount),
            "target_physical": _rows(target),
            "mount_effective_shift": {
                "mm": float(1000 * np.linalg.norm(mount_eff[:3, 3] - mount[:3, 3])),
                "deg": _angle_deg(d_mount[:3, :3]),
            },
            "systematic_rms_px": systematic_px,
            "noise": {
                "pixel_px": sigma_px,
                "joint_deg": sigma_joint_deg,
                "dh_length_mm": dh_len_mm,
                "dh_angle_deg": dh_ang_deg,
            },
            "low_motion": bool(low_motion),
            "dh_nominal": _rows(ARM_DH),
            "dh_real": _rows(dh_real),
            "joints_home_rad": [float(v) for v in q_home],
            "joints_true_rad": [[float(v) for v in q] for q in truth_q],
            "base_T_flange_true": true_flanges,
            "edge_margin_px": margin,
        }
    )
    return doc, tru


def _effective_mount(
    setup: str,
    mount: np.ndarray,
    target: np.ndarray,
    joints: list,
    views: list,
    points: np.ndarray,
    f: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """The mount and target pose that explain the views best through the *nominal* kinematics.

    Near a set of joint positions the real arm is, to first order, the nominal arm with one
    fixed transform on the base side and one on the flange side; those are indistinguishable
    from a different mount and target pose, so no solver can see them. This fits the mount and
    target pose (noise-free joints, nominal FK) to the true views, in normalized image
    coordinates; the result is the truth a perfect solver converges to, and the rest of the DH
    error is what acts as systematic noise (its RMS returned in pixels, `f` times normalized).
    """
    nominal = [arm_fk(q, ARM_DH) for q in joints]
    seen = [(C, points[vis]) for C, vis in views]

    def apply(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _pose(_rot(p[0:3]), p[3:6]) @ mount, _pose(_rot(p[6:9]), p[9:12]) @ target

    def normalized(C: np.ndarray, pts: np.ndarray) -> np.ndarray:
        pc = pts @ C[:3, :3].T + C[:3, 3]
        return pc[:, :2] / pc[:, 2:3]

    wanted = [normalized(C, pts) for C, pts in seen]

    def residual(p: np.ndarray) -> np.ndarray:
        X, Y = apply(p)
        out = []
        for F, (_, pts), goal in zip(nominal, seen, wanted, strict=False):
            C = _inv(F @ X) @ Y if setup == "eye_in_hand" else _inv(X) @ F @ Y
            out.append((normalized(C, pts) - goal).ravel())
        return f * np.concatenate(out)

    sol = least_squares(
        residual, np.zeros(12), x_scale=np.r_[[1e-4] * 3, [1e-4] * 3, [1e-4] * 3, [1e-4] * 3]
    )
    X, Y = apply(sol.x)
    return X, Y, float(np.sqrt(np.mean(sol.fun**2)))


# ---------------------------------------------------------------------------------------------
# documents


def _document(
    setup: str, lens: _Lens, cols: int, rows: int, square: float, frames: list, meta: dict
) -> dict:
    return {
        "format": FORMAT,
        "setup": setup.replace("_", "-"),
        "target": _target_block(cols, rows, square),
        "camera": lens.block(),
        "meta": {"created_by": "benchmarks/independent_scenes.py", **meta},
        "frames": frames,
    }


def _truth_block(
    generator: str,
    seed: int,
    setup: str,
    mount: np.ndarray,
    target: np.ndarray,
    lens: _Lens,
    cols: int,
    rows: int,
    square: float,
) -> dict:
    in_hand = setup == "eye_in_hand"
    return {
        "generator": generator,
        "seed": int(seed),
        "setup": setup,
        "mount_name": "flange_T_camera" if in_hand else "base_T_camera",
        "target_name": "base_T_target" if in_hand else "flange_T_target",
        "mount": _rows(mount),
        "target": _rows(target),
        "camera": lens.block(),
        "board": _target_block(cols, rows, square),
    }


_CACHE: dict[tuple[str, int, str], tuple[dict, dict]] = {}


def _build(generator: str, seed: int, setup: str) -> tuple[dict, dict]:
    setup = _setup_key(setup)
    key = (generator, int(seed), setup)
    if key not in _CACHE:
        if generator == "sphere":
            _CACHE[key] = _build_sphere(int(seed), setup)
        elif generator == "arm":
            _CACHE[key] = _build_arm(int(seed), setup)
        else:
            msg = f"generator: expected one of {GENERATORS}, got {generator!r}"
            raise ValueError(msg)
    return _CACHE[key]


def scene(generator: str, seed: int, setup: str, *, robot: bool = False) -> dict:
    """A clean `handeye.dataset/1` document (corner frames), deterministic in its arguments.

    With `robot` (generator "arm" only) the document also carries the arm's nominal DH table
    (top-level `robot`) and every frame's `joints_rad` (the noisy joint readings), so that a
    solve can calibrate the kinematics; by default the joints are only in each frame's `meta`.
    """
    doc = copy.deepcopy(_build(generator, seed, setup)[0])
    if robot:
        if generator != "arm":
            msg = "robot=True needs generator 'arm' (the sphere has no joints)"
            raise ValueError(msg)
        doc["robot"] = {"dh": _rows(ARM_DH), "convention": "standard"}
        for frame in doc["frames"]:
            frame["joints_rad"] = list(frame["meta"]["joints_rad"])
    return doc


def truth(generator: str, seed: int, setup: str) -> dict:
    """The scene's ground truth: `mount` (flange_T_camera / base_T_camera), `target`
    (base_T_target / flange_T_target), their names, the camera, the noise levels, the true
    flange poses and more ("arm": effective mount and target, see the module docstring)."""
    return copy.deepcopy(_build(generator, seed, setup)[1])


def write(folder: Path, doc: dict) -> None:
    """Write `doc` as folder/dataset.json (the folder is created)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / "dataset.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(folder / "dataset.json")


def low_level_stats(doc: dict) -> dict:
    """n_frames, mean corners per frame, robot travel span (largest distance between two flange
    positions, m), max tilt (largest angle of a flange z axis from the mean orientation's, deg),
    max rotation (largest flange rotation from the mean orientation, roll included, deg) and the
    largest view tilt of the board from the line of sight (deg, by PnP on the corners)."""
    frames = doc["frames"]
    poses = np.array([np.asarray(f["base_T_flange"], float) for f in frames])
    positions = poses[:, :3, 3]
    span = (
        float(np.max(np.linalg.norm(positions[:, None] - positions[None], axis=2)))
        if len(poses) > 1
        else 0.0
    )
    rotations = Rotation.from_matrix(poses[:, :3, :3])
    mean = rotations.mean()
    turns = np.degrees(np.linalg.norm((mean.inv() * rotations).as_rotvec(), axis=1))
    mean_z = mean.as_matrix()[:, 2]
    tilts = np.degrees(np.arccos(np.clip(poses[:, :3, 2] @ mean_z, -1.0, 1.0)))
    counts = [len(f["corners"]["ids"]) for f in frames if "corners" in f]
    view_tilt = None
    target, camera = doc.get("target", {}), doc.get("camera")
    if target.get("type") == "chessboard" and camera is not None:
        cols, rows = target["inner_corners"]
        pts = _board_points(cols, rows, target["square_size_m"])
        K, dist = np.asarray(camera["K"], float), np.asarray(camera["dist"], float)
        view_tilt = 0.0
        for f in frames:
            ids = np.asarray(f["corners"]["ids"])
            pix = np.asarray(f["corners"]["pixels"], float)
            ok, rvec, tvec = cv2.solvePnP(pts[ids], pix, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
            if ok:
                R, _ = cv2.Rodrigues(rvec)
                view_tilt = max(view_tilt, _facing(_pose(R, tvec.ravel()))[1])
    return {
        "n_frames": len(frames),
        "corners_per_frame": float(np.mean(counts)) if counts else 0.0,
        "travel_span_m": span,
        "max_tilt_deg": float(np.max(tilts)) if len(tilts) else 0.0,
        "max_rotation_deg": float(np.max(turns)) if len(turns) else 0.0,
        "max_view_tilt_deg": view_tilt,
    }


# ---------------------------------------------------------------------------------------------
# self-check: solve clean scenes with the handeye CLI and compare with the truth


def _mount_error(result: dict, tru: dict, key: str = "mount") -> dict:
    """The solved mount against the truth's `key`: error norms, std norms, the largest
    per-axis |error| / std and the Mahalanobis distance under the reported covariance."""
    est = np.asarray(result[tru["mount_name"]], float)
    true = np.asarray(tru[key], float)
    dt_mm = (est[:3, 3] - true[:3, 3]) * 1000  # in the mount's parent frame
    dr_deg = np.degrees(_rotvec(est[:3, :3] @ true[:3, :3].T))  # about the parent's axes
    std = result.get("std") or {}
    out = {"t_err_mm": float(np.linalg.norm(dt_mm)), "r_err_deg": float(np.linalg.norm(dr_deg))}
    if std.get("translation_mm") and std.get("rotation_deg"):
        st, sr = np.asarray(std["translation_mm"], float), np.asarray(std["rotation_deg"], float)
        out["t_std_mm"] = float(np.linalg.norm(st))
        out["r_std_deg"] = float(np.linalg.norm(sr))
        out["max_z"] = float(max(np.max(np.abs(dt_mm) / st), np.max(np.abs(dr_deg) / sr)))
    cov = result.get("covariance")
    if cov is not None:
        e = np.concatenate([np.radians(dr_deg), dt_mm / 1000])
        out["mahalanobis"] = float(np.sqrt(e @ np.linalg.solve(np.asarray(cov, float), e)))
    return out


def _self_check(
    generators: list[str], setups: list[str], seeds: list[int], keep: Path | None
) -> int:
    exe = Path(sys.executable).with_name("handeye")
    cmd0 = [str(exe)] if exe.exists() else [sys.executable, "-m", "handeye"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    header = (
        f"{'generator':9} {'setup':11} {'seed':>4} {'frames':>6} {'span_m':>6} {'tilt':>5} "
        f"{'t_err_mm':>8} {'t_std_mm':>8} {'r_err_deg':>9} {'r_std_deg':>9} {'max_z':>6} "
        f"{'mahal':>6} {'phys_z':>6}  verdict   check"
    )
    print(header)
    bad = 0
    with tempfile.TemporaryDirectory() as tmpdir:
        root = keep if keep is not None else Path(tmpdir)
        for generator in generators:
            for setup in setups:
                for seed in seeds:
                    folder = root / f"{generator}-{setup}-{seed}"
                    doc, tru = scene(generator, seed, setup), truth(generator, seed, setup)
                    write(folder, doc)
                    stats = low_level_stats(doc)
                    run = subprocess.run(
                        ["nice", "-n", "10", *cmd0, "-q", "solve", str(folder), "--json"],
                        capture_output=True,
                        text=True,
                        env=env,
                    )
                    try:
                        result = json.loads(run.stdout)
                    except json.JSONDecodeError:
                        print(
                            f"{generator:9} {setup:11} {seed:4d}  solve failed (exit {run.returncode}): "
                            f"{run.stderr.strip()[-300:]}"
                        )
                        bad += 1
                        continue
                    err = _mount_error(result, tru)
                    level = result["verdict"]["level"]
                    z = err.get("max_z", float("nan"))
                    phys = (
                        _mount_error(result, tru, "mount_physical").get("max_z", float("nan"))
                        if "mount_physical" in tru
                        else z
                    )
                    ok = level != "FAIL" and z < 4.0
                    bad += not ok
                    print(
                        f"{generator:9} {setup:11} {seed:4d} {stats['n_frames']:6d} "
                        f"{stats['travel_span_m']:6.3f} {stats['max_tilt_deg']:5.1f} "
                        f"{err['t_err_mm']:8.3f} {err.get('t_std_mm', float('nan')):8.3f} "
                        f"{err['r_err_deg']:9.4f} {err.get('r_std_deg', float('nan')):9.4f} "
                        f"{z:6.2f} {err.get('mahalanobis', float('nan')):6.2f} {phys:6.2f}  {level:8}  "
                        f"{'ok' if ok else 'MISS'}"
                        + (
                            "  " + ",".join(d["code"] for d in result.get("diagnosis", []))
                            if result.get("diagnosis")
                            else ""
                        )
                    )
                    sys.stdout.flush()
    return 1 if bad else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--seeds", type=int, default=4, help="N seeds from --first-seed (default 4)"
    )
    parser.add_argument("--first-seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--generator", choices=GENERATORS, action="append")
    parser.add_argument("--setup", choices=SETUPS, action="append")
    parser.add_argument(
        "--keep", type=Path, help="write the scenes under this folder and keep them"
    )
    args = parser.parse_args()
    return _self_check(
        args.generator or list(GENERATORS),
        args.setup or list(SETUPS),
        list(range(args.first_seed, args.first_seed + args.seeds)),
        args.keep,
    )


if __name__ == "__main__":
    sys.exit(main())
