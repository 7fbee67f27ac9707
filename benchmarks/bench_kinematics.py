"""Kinematic calibration: the mount on arms with DH error, against the Cramér-Rao bound.

Run: .venv/bin/python benchmarks/bench_kinematics.py [--seeds N] [--heldout-seeds N] [--workers N]
    [--cells a,b] [--poses N] [--no-write | --out FILE]
Writes the section benchmarks/results/bench_kinematics.md (`--no-write`: print only) and prints
it; progress per seed goes to stderr.

Each scene is a corner-level simulated cell (`handeye.sim.cells.kinematic_cell`, seed s:
`default_rng(s)`): the arm's nominal model, a true model with a DH error drawn once
(`RobotNoise()`: 0.1 mm per length, 0.01 deg per angle, joint zeros included), repeatability
noise, 20 reachable views, 0.02 px corner noise (the rendered demo's). Errors are scored
against the mount the data determine (`cell.mount`: the physical mount with the DH parts no
hand-eye data separate from it folded in).

Per scene the default `handeye solve` path runs twice (`prepare_frames` then `fit_prepared`,
default options): with the joint positions and the nominal arm (the bundle's kinematic
calibration, `kinematics="auto"`), and without them (robot poses only: the DH error is then a
systematic robot error, which only the reported uncertainty can account for). The closed forms
(OpenCV's `calibrateHandEye` methods) come from the same fit's comparison.

Peer: `vision-calibration` (calibration-rs bindings, `peer_vision_calibration.py`,
`run_single_cam_handeye`) on the same scenes: the same reported robot poses and detections. It
always calibrates the intrinsics itself and estimates per-view robot-pose corrections; it has no
joint or kinematic model, so it sits beside the solve without joint positions. Scored against the
same determined mount; its time is its call alone. Not installed or raising: a failure per seed.

CRB, independent of the estimator's information code (`PixelModel`, `_crb`): the mount block of
the inverse Fisher information of the pixels, from a central finite-difference Jacobian of the
camera's `project` of every corner through the true arm's forward kinematics
(`ArmModel.flange_matrix`), with the DH table (4 entries per joint), the physical mount and the
target pose as parameters, and each move's repeatability error as 6 nuisance parameters per
frame with the simulator's prior (N(0, repeatability) per axis; joint errors too when the
encoder noise is not 0, which it is in these cells); pixel noise `PIXEL_NOISE_PX`, white. No prior
on the DH table. A DH entry whose column lies, to `FD_IDENTIFIABLE_RTOL`, in the span of the
mount's, the target's and the DH columns kept before it is held at its true value: the first
link's pre-joint and the last link's post-joint parts (which the determined mount folds in;
holding them at the truth instead of the nominal changes the mount by a constant transform,
which leaves the RSS sizes unchanged) and exact trade-offs such as parallel axes. Cross-check
(notes): the bound from the estimator's own `ChainAt.reduced_information`, whose free set comes
from `identifiable` and which includes the solver's weak DH priors. Sizes are root sums of
squares (RSS): error `|t^ - t|` and the rotation angle; 1-sigma `sqrt(trace)` of the covariance
block, so for an honest, unbiased estimator RMS(error / sigma) is about 1.

Seeds: 0..N-1 per cell (seed 0 is also a test's seed) and, as a held-out row, seeds 100..
(`HELDOUT_START`; no test uses them).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import multiprocessing
import os
import platform
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
import peer_vision_calibration as peer
from scipy.spatial.transform import Rotation
from stamp import commit

from handeye.calibration import fit_prepared
from handeye.calibration.prepare import PreparedFrames, prepare_frames
from handeye.choices import Setup
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics import PANDA, UR5E, UR10E
from handeye.kinematics.arm import ArmModel, UnreachablePoseError
from handeye.kinematics.corrections import KinematicSet, candidate_parameters, identifiable
from handeye.sim.cells import KinematicCell, kinematic_cell
from handeye.sim.noise import RobotNoise
from handeye.solvers.bundle import ChainAt, NoiseLevels, mount_covariance_from_information

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_kinematics.md"
PIXEL_NOISE_PX = 0.02
"""Corner noise of the cells (the rendered demo's), pixels per coordinate."""
ARMS: dict[str, ArmModel] = {"ur5e": UR5E, "ur10e": UR10E, "panda": PANDA}
CELLS: dict[str, tuple[Setup, str]] = {
    "ur5e-eye-in-hand": (Setup.EYE_IN_HAND, "ur5e"),
    "panda-eye-to-hand": (Setup.EYE_TO_HAND, "panda"),
    "ur10e-eye-in-hand": (Setup.EYE_IN_HAND, "ur10e"),
}
MODES = ("joints", "plain")
"""With joint positions and the arm model; robot poses only."""

# Criteria of issue 10.
MAX_RMS_TRANS_M = 0.05e-3
MAX_RMS_ROT_RAD = float(np.deg2rad(0.005))
MAX_CRB_RATIO = 1.2
COVERAGE_K = 2.0
"""A seed is covered when |error| <= COVERAGE_K * reported RSS 1-sigma."""
MIN_COVERAGE = 0.9
Z_RANGE = (0.7, 1.4)
"""Honest band of RMS(error / reported RSS 1-sigma)."""
DH_KINDS = ("theta_offset_rad", "d_m", "a_m", "alpha_rad")
"""The DH entries of every joint, in the order of the bound's DH parameters."""
FD_STEP = 1e-6
"""Central-difference step of the bound's Jacobian, radians and metres."""
FD_IDENTIFIABLE_RTOL = 1e-6
"""A DH column within this fraction of its norm of the span of the mount, the target and the
DH columns kept before it is left out of the bound (held at its true value)."""
HELDOUT_START = 100
"""First held-out seed: seeds HELDOUT_START.. are used by no test."""


def _rss_sigma(cov: Any) -> tuple[float, float]:
    """(rotation rad, translation m) RSS 1-sigma of a 6x6 (w, v) covariance."""
    c = np.asarray(cov, dtype=np.float64)
    return float(np.sqrt(np.trace(c[:3, :3]))), float(np.sqrt(np.trace(c[3:, 3:])))


def _joints(cell: KinematicCell) -> list[list[float]]:
    return [[float(v) for v in q] for q in cell.joints_rad]


def _rigid(rotvec: np.ndarray, translation: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    out[:3, 3] = translation
    return out


def _moved(matrix: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """`matrix` moved by a left rotation delta[:3] (rad) and a translation delta[3:] (m)."""
    out = matrix.copy()
    out[:3, :3] = Rotation.from_rotvec(delta[:3]).as_matrix() @ matrix[:3, :3]
    out[:3, 3] = matrix[:3, 3] + delta[3:]
    return out


class PixelModel:
    """The cell's corner pixels as the simulator makes them, from explicit parameters.

    `pixels_i = project(camera_T_target(FK(q_i; DH) @ R_i))`: the true arm's forward kinematics
    (`ArmModel.flange_matrix`) with its DH table as parameters, the move's repeatability error
    `R_i` (rotation vector, translation; per frame, drawn N(0, sigma) per axis by the
    simulator), the physical mount and target pose, the camera's `project`. With encoder noise
    the joint errors of every frame are parameters too. None of the bundle's code is used.
    """

    def __init__(self, cell: KinematicCell) -> None:
        robot = cell.scene.robot
        self.setup = cell.setup
        self.camera = cell.camera
        self.true_arm = robot.true_model
        self.n = self.true_arm.n_joints
        self.noise = robot.noise
        self.joints = [np.asarray(q, dtype=np.float64) for q in cell.joints_rad]
        self.points = [np.asarray(d.object_points, dtype=np.float64) for d in cell.detections]
        self.observed = [
            np.asarray(d.pixels, dtype=np.float64).reshape(-1) for d in cell.detections
        ]
        self.dh = np.concatenate([getattr(self.true_arm, kind) for kind in DH_KINDS])
        self.mount = cell.scene.mount.as_matrix()
        self.target = cell.scene.target_pose.as_matrix()
        self.n_joint_noise = self.n if self.noise.encoder_sigma_rad > 0 else 0
        # The true per-frame robot errors: R_i = FK_true(q_i)^-1 true_base_T_flange_i.
        self.nuisance = []
        for q, at in zip(self.joints, cell.true_base_T_flange, strict=True):
            repeat = np.linalg.inv(self.true_arm.flange_matrix(q)) @ at.as_matrix()
            rotvec = Rotation.from_matrix(repeat[:3, :3]).as_rotvec()
            self.nuisance.append(
                np.concatenate([rotvec, repeat[:3, 3], np.zeros(self.n_joint_noise)])
            )
        self.prior_std = np.concatenate(
            [
                np.full(3, self.noise.repeatability_rot_sigma_rad),
                np.full(3, self.noise.repeatability_trans_sigma_m),
                np.full(self.n_joint_noise, self.noise.encoder_sigma_rad),
            ]
        )

    def arm_at(self, dh: np.ndarray) -> ArmModel:
        n = self.n
        return dataclasses.replace(
            self.true_arm, **{kind: dh[k * n : (k + 1) * n] for k, kind in enumerate(DH_KINDS)}
        )

    def frame(
        self, i: int, arm: ArmModel, mount: np.ndarray, target: np.ndarray, nuisance: np.ndarray
    ) -> np.ndarray:
        """Frame i's pixels, flattened (u0, v0, u1, ...)."""
        q = self.joints[i] + (nuisance[6:] if self.n_joint_noise else 0.0)
        flange = arm.flange_matrix(q) @ _rigid(nuisance[:3], nuisance[3:6])
        if self.setup is Setup.EYE_IN_HAND:
            camera_T_target = np.linalg.inv(flange @ mount) @ target
        else:
            camera_T_target = np.linalg.inv(mount) @ flange @ target
        points = self.points[i] @ camera_T_target[:3, :3].T + camera_T_target[:3, 3]
        return self.camera.project(points).reshape(-1)

    def all_frames(
        self, dh: np.ndarray, mount: np.ndarray, target: np.ndarray, *, true_nuisance: bool = False
    ) -> np.ndarray:
        """Every frame's pixels, with the robot errors at their prior mean (0) or true values."""
        arm = self.arm_at(dh)
        zero = np.zeros(self.prior_std.size)
        return np.concatenate(
            [
                self.frame(i, arm, mount, target, self.nuisance[i] if true_nuisance else zero)
                for i in range(len(self.joints))
            ]
        )

    def global_jacobian(self) -> np.ndarray:
        """Central differences of every pixel: columns mount (6), target (6), then DH (4n).

        At the true DH table, mount and target, and the robot errors at their prior mean (0):
        there the constant base and tool parts of the DH table trade exactly against the
        target and the mount (a frame's nonzero error would make them look weakly separable).
        """
        columns = []
        for k in range(12):
            step = np.zeros(6)
            step[k % 6] = FD_STEP
            if k < 6:
                plus = self.all_frames(self.dh, _moved(self.mount, step), self.target)
                minus = self.all_frames(self.dh, _moved(self.mount, -step), self.target)
            else:
                plus = self.all_frames(self.dh, self.mount, _moved(self.target, step))
                minus = self.all_frames(self.dh, self.mount, _moved(self.target, -step))
            columns.append((plus - minus) / (2.0 * FD_STEP))
        for k in range(self.dh.size):
            step = np.zeros(self.dh.size)
            step[k] = FD_STEP
            plus = self.all_frames(self.dh + step, self.mount, self.target)
            minus = self.all_frames(self.dh - step, self.mount, self.target)
            columns.append((plus - minus) / (2.0 * FD_STEP))
        return np.stack(columns, axis=1)

    def nuisance_jacobian(self, i: int) -> np.ndarray:
        """Central differences of frame i's pixels in its own robot errors (at 0)."""
        arm = self.arm_at(self.dh)
        columns = []
        for k in range(self.prior_std.size):
            step = np.zeros(self.prior_std.size)
            step[k] = FD_STEP
            plus = self.frame(i, arm, self.mount, self.target, step)
            minus = self.frame(i, arm, self.mount, self.target, -step)
            columns.append((plus - minus) / (2.0 * FD_STEP))
        return np.stack(columns, axis=1)


def _identifiable_columns(jac: np.ndarray, n_fixed: int) -> list[int]:
    """Greedy: the first `n_fixed` columns, then each one not in the span of those kept."""
    basis, _ = np.linalg.qr(jac[:, :n_fixed])
    keep = list(range(n_fixed))
    for k in range(n_fixed, jac.shape[1]):
        col = jac[:, k]
        norm = float(np.linalg.norm(col))
        if norm == 0.0:
            continue
        residual = col - basis @ (basis.T @ col)
        if float(np.linalg.norm(residual)) > FD_IDENTIFIABLE_RTOL * norm:
            keep.append(k)
            basis = np.concatenate([basis, (residual / np.linalg.norm(residual))[:, None]], axis=1)
    return keep


def _crb(cell: KinematicCell, pixel_noise_px: float = PIXEL_NOISE_PX) -> dict[str, Any]:
    """The mount's Cramér-Rao bound from a finite-difference Fisher matrix (module docstring)."""
    model = PixelModel(cell)
    jac = model.global_jacobian()
    keep = _identifiable_columns(jac, 12)
    jac = jac[:, keep]
    sizes = [p.size for p in model.observed]
    rows = np.cumsum([0, *sizes])
    var_px = pixel_noise_px**2
    info = np.zeros((len(keep), len(keep)))
    prior_info = np.diag(1.0 / model.prior_std**2)
    for i in range(len(sizes)):
        jg = jac[rows[i] : rows[i + 1]]
        jr = model.nuisance_jacobian(i)
        cross = jg.T @ jr / var_px
        nuisance_info = jr.T @ jr / var_px + prior_info
        info += jg.T @ jg / var_px - cross @ np.linalg.solve(nuisance_info, cross.T)
    mount_cov = np.linalg.inv(info)[:6, :6]
    rot, trans = _rss_sigma(mount_cov)
    predicted = model.all_frames(model.dh, model.mount, model.target, true_nuisance=True)
    residual = np.concatenate(model.observed) - predicted
    return {
        "rot": rot,
        "trans": trans,
        "free": tuple(k - 12 for k in keep[12:]),
        "n_free": len(keep) - 12,
        "residual_px": float(np.sqrt(np.mean(residual**2))),
    }


def _crb_package(cell: KinematicCell, arm: ArmModel) -> dict[str, Any]:
    """Cross-check only: the bound from the estimator's own information code."""
    noise = RobotNoise()
    free = identifiable(arm, cell.joints_rad, candidate_parameters(KinematicSet.DH, arm.n_joints))
    chain = ChainAt(
        setup=cell.setup,
        mount=cell.mount,
        target_pose=cell.target_pose,
        base_T_flange=list(cell.base_T_flange),
        detections=list(cell.detections),
        camera=cell.camera,
        robot=arm,
        joints_rad=_joints(cell),
        kinematics=free,
    )
    info = chain.reduced_information(
        NoiseLevels(
            pixel_noise_px=PIXEL_NOISE_PX,
            robot_trans_noise_m=noise.repeatability_trans_sigma_m,
            robot_rot_noise_rad=noise.repeatability_rot_sigma_rad,
        )
    )
    rot, trans = _rss_sigma(mount_covariance_from_information(info))
    return {"rot": rot, "trans": trans, "free": tuple(free)}


def cell_frames(cell: KinematicCell, **given: Any) -> PreparedFrames:
    """The cell's reported poses and detections as `handeye solve` prepares them (`given`:
    `robot`, `joints_rad`)."""
    return prepare_frames(
        setup=cell.setup,
        target=cell.scene.target,
        camera=cell.camera,
        base_T_flange=list(cell.base_T_flange),
        corners=list(cell.detections),
        **given,
    )


def _solve(cell: KinematicCell, arm: ArmModel, *, joints: bool) -> dict[str, Any]:
    extra: dict[str, Any] = {"robot": arm, "joints_rad": _joints(cell)} if joints else {}
    prepared = cell_frames(cell, **extra)
    start = time.perf_counter()
    fit = fit_prepared(prepared)
    elapsed = time.perf_counter() - start
    ref = fit.refinement
    sig_rot, sig_trans = _rss_sigma(fit.covariance)
    closed: dict[str, tuple[float, float] | None] = {}
    for outcome in fit.comparison.outcomes:
        if outcome.failed or outcome.result is None:
            closed[outcome.method.value] = None
        else:
            m = outcome.result.mount
            closed[outcome.method.value] = (
                float(m.rotation_angle_to(cell.mount)),
                float(m.translation_distance_to(cell.mount)),
            )
    kin = getattr(ref, "kinematics", None)
    return {
        "rot": float(fit.mount.rotation_angle_to(cell.mount)),
        "trans": float(fit.mount.translation_distance_to(cell.mount)),
        "sig_rot": sig_rot,
        "sig_trans": sig_trans,
        "kinematics": kin.chosen.value if kin is not None else "-",
        "robot_model": ref.robot_model.value,
        "rejected": len(ref.rejected_frames),
        "time": elapsed,
        "closed": closed,
    }


def _solve_peer(cell: KinematicCell) -> dict[str, Any]:
    """The peer on the same reported robot poses and detections (no joints, intrinsics free)."""
    if not peer.available():
        return {"failed": f"{peer.PEER_DISTRIBUTION} not installed"}
    cam = cell.camera
    out = peer.solve_on_detections(cell.setup, cell.base_T_flange, cell.detections, cam)
    mount = Pose.from_matrix(out["mount"])
    raw = out["raw"]
    return {
        "rot": float(mount.rotation_angle_to(cell.mount)),
        "trans": float(mount.translation_distance_to(cell.mount)),
        "time": float(out["seconds"]),
        "reproj": float(raw["mean_reproj_error_px"]),
        "dk": float(max(abs(v) for v in raw["intrinsics_delta"].values())),
    }


def _start_worker() -> None:
    # One BLAS thread per process: the processes fill the cores, and the bundle's small
    # matrices run no faster on several (as `handeye.validation.crossval` does for its fold processes).
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
    logging.disable(logging.WARNING)


def run_seed(cell_name: str, seed: int, n_poses: int, group: str) -> dict[str, Any]:
    """One scene: the CRB and both solves (plain values only, to cross processes)."""
    setup, arm_name = CELLS[cell_name]
    row: dict[str, Any] = {"cell": cell_name, "seed": seed, "group": group}
    try:
        cell = kinematic_cell(
            rng=np.random.default_rng(seed),
            setup=setup,
            robot_model=ARMS[arm_name],
            n_poses=n_poses,
        )
    except (InvalidInputError, UnreachablePoseError) as err:  # no scene for this seed
        row["skipped"] = str(err)
        return row
    arm = cell.scene.robot.model
    try:
        row["crb"] = _crb(cell)
    except (HandEyeError, np.linalg.LinAlgError) as err:
        row["crb"] = {"failed": f"{type(err).__name__}: {err}"}
    try:
        row["crb_package"] = _crb_package(cell, arm)
    except HandEyeError as err:
        row["crb_package"] = {"failed": f"{type(err).__name__}: {err}"}
    for mode in MODES:
        try:
            row[mode] = _solve(cell, arm, joints=mode == "joints")
        except HandEyeError as err:
            row[mode] = {"failed": f"{type(err).__name__}: {err}"}
        except Exception as err:  # a bug in one seed must not end the run
            row[mode] = {"failed": f"unexpected {type(err).__name__}: {err}"}
    try:
        row["peer"] = _solve_peer(cell)
    except Exception as err:  # the peer raising is its failure on this seed, not the run's
        row["peer"] = {"failed": f"{type(err).__name__}: {err}"}
    return row


def _progress(row: dict[str, Any], done: int, total: int) -> str:
    head = f"[{done}/{total}] {row['cell']} seed {row['seed']}:"
    if "skipped" in row:
        return f"{head} skipped ({row['skipped']})"
    parts = [head]
    crb = row["crb"]
    if "failed" in crb:
        parts.append(f"CRB failed ({crb['failed']});")
    else:
        parts.append(
            f"CRB {1e3 * crb['trans']:.4f} mm {np.rad2deg(crb['rot']):.5f} deg "
            f"({crb['n_free']} DH free, model residual {crb['residual_px']:.4f} px);"
        )
        pkg = row["crb_package"]
        if "failed" not in pkg:
            parts.append(
                f"package bound / FD bound {pkg['trans'] / crb['trans']:.3f}, "
                f"{pkg['rot'] / crb['rot']:.3f};"
            )
    for mode in MODES:
        r = row[mode]
        if "failed" in r:
            parts.append(f"{mode} FAILED ({r['failed']});")
            continue
        parts.append(
            f"{mode} {1e3 * r['trans']:.4f} mm {np.rad2deg(r['rot']):.5f} deg "
            f"(sigma {1e3 * r['sig_trans']:.4f} mm {np.rad2deg(r['sig_rot']):.5f} deg, "
            f"kin {r['kinematics']}, robot {r['robot_model']}, rejected {r['rejected']}, "
            f"{r['time']:.1f} s);"
        )
    pr = row["peer"]
    if "failed" in pr:
        parts.append(f"peer FAILED ({pr['failed']})")
    else:
        parts.append(
            f"peer {1e3 * pr['trans']:.4f} mm {np.rad2deg(pr['rot']):.5f} deg "
            f"({pr['time']:.3f} s, reproj {pr['reproj']:.3f} px, max |dK| {pr['dk']:.3f} px)"
        )
    return " ".join(parts)


def _rms(values: Sequence[float]) -> float:
    if not values:
        return float("nan")
    return float(np.sqrt(np.mean(np.square(np.asarray(values, dtype=np.float64)))))


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Aggregates of one cell's seeds (skipped seeds excluded)."""
    run = [r for r in rows if "skipped" not in r]
    out: dict[str, Any] = {
        "run": len(run),
        "skipped": sorted(r["seed"] for r in rows if "skipped" in r),
    }
    crb_ok = [r for r in run if "failed" not in r["crb"]]
    out["crb_failed"] = len(run) - len(crb_ok)
    out["crb_trans"] = _rms([r["crb"]["trans"] for r in crb_ok])
    out["crb_rot"] = _rms([r["crb"]["rot"] for r in crb_ok])
    out["n_free"] = sorted({r["crb"]["n_free"] for r in crb_ok})
    out["residual_px"] = _rms([r["crb"]["residual_px"] for r in crb_ok])
    both = [r for r in crb_ok if "failed" not in r.get("crb_package", {"failed": "absent"})]
    out["package_ratio"] = (
        (
            _rms([r["crb_package"]["trans"] for r in both])
            / _rms([r["crb"]["trans"] for r in both]),
            _rms([r["crb_package"]["rot"] for r in both]) / _rms([r["crb"]["rot"] for r in both]),
        )
        if both
        else (float("nan"), float("nan"))
    )
    out["same_free"] = sum(
        1 for r in both if tuple(r["crb"]["free"]) == tuple(r["crb_package"]["free"])
    )
    out["package_compared"] = len(both)
    for mode in MODES:
        ok = [r[mode] for r in run if "failed" not in r[mode]]
        s: dict[str, Any] = {"ok": len(ok), "failed": len(run) - len(ok)}
        s["failures"] = [
            f"seed {r['seed']}: {r[mode]['failed']}" for r in run if "failed" in r[mode]
        ]
        s["trans"] = _rms([r["trans"] for r in ok])
        s["rot"] = _rms([r["rot"] for r in ok])
        s["sig_trans"] = _rms([r["sig_trans"] for r in ok])
        s["sig_rot"] = _rms([r["sig_rot"] for r in ok])
        # Coverage over every seed run: a failed solve counts as a miss.
        n = max(len(run), 1)
        s["cover_trans"] = sum(r["trans"] <= COVERAGE_K * r["sig_trans"] for r in ok) / n
        s["cover_rot"] = sum(r["rot"] <= COVERAGE_K * r["sig_rot"] for r in ok) / n
        s["z_trans"] = _rms([r["trans"] / r["sig_trans"] for r in ok])
        s["z_rot"] = _rms([r["rot"] / r["sig_rot"] for r in ok])
        s["kinematics"] = Counter(r["kinematics"] for r in ok)
        s["robot_model"] = Counter(r["robot_model"] for r in ok)
        s["rejected"] = sum(r["rejected"] for r in ok)
        s["time_mean"] = float(np.mean([r["time"] for r in ok])) if ok else float("nan")
        s["time_max"] = float(np.max([r["time"] for r in ok])) if ok else float("nan")
        # The RMS error over the RMS CRB of the same seeds.
        paired = [r for r in run if "failed" not in r[mode] and "failed" not in r["crb"]]
        for key in ("trans", "rot"):
            err = _rms([r[mode][key] for r in paired])
            crb = _rms([r["crb"][key] for r in paired])
            s[f"crb_ratio_{key}"] = err / crb if paired else float("nan")
        out[mode] = s
    ok_peer = [r["peer"] for r in run if "failed" not in r["peer"]]
    out["peer"] = {
        "ok": len(ok_peer),
        "failed": len(run) - len(ok_peer),
        "failures": [
            f"seed {r['seed']}: {r['peer']['failed']}" for r in run if "failed" in r["peer"]
        ],
        "trans": _rms([r["trans"] for r in ok_peer]),
        "rot": _rms([r["rot"] for r in ok_peer]),
        "time_mean": float(np.mean([r["time"] for r in ok_peer])) if ok_peer else float("nan"),
        "time_max": float(np.max([r["time"] for r in ok_peer])) if ok_peer else float("nan"),
        "reproj": float(np.mean([r["reproj"] for r in ok_peer])) if ok_peer else float("nan"),
        "dk": _rms([r["dk"] for r in ok_peer]),
    }
    # Closed forms: the same data in both modes; take them from whichever solve ran.
    closed: dict[str, list[tuple[float, float]]] = {}
    closed_failed: Counter[str] = Counter()
    for r in run:
        src = next((r[m] for m in MODES if "failed" not in r[m]), None)
        if src is None:
            continue
        for method, value in src["closed"].items():
            closed.setdefault(method, [])
            if value is None:
                closed_failed[method] += 1
            else:
                closed[method].append(value)
    ranked = sorted(
        (
            (_rms([v[1] for v in vals]), _rms([v[0] for v in vals]), method, len(vals))
            for method, vals in closed.items()
            if vals
        ),
    )
    out["closed"] = ranked
    out["closed_failed"] = closed_failed
    return out


def _mm(value: float) -> str:
    return f"{1e3 * value:.4f}"


def _deg(value: float) -> str:
    return f"{np.rad2deg(value):.5f}"


def _pct(value: float) -> str:
    return f"{100 * value:.0f} %"


def _counts(counter: Counter[str]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counter.items())) or "-"


def _check(ok: bool, text: str) -> str:
    return f"- [{'x' if ok else ' '}] {text}"


def report(
    summaries: dict[str, dict[str, Any]],
    *,
    command: str,
    wall: float,
    n_poses: int,
    seeds: str,
) -> str:
    noise = RobotNoise()
    lines = [
        "# bench_kinematics: kinematic calibration against the Cramér-Rao bound",
        "",
        f"Command: `{command}` at commit {commit()} (wall {wall:.0f} s; {platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, load average at the end "
        f"{os.getloadavg()[0]:.1f})",
        "",
        f"Scenes: `handeye.sim.cells.kinematic_cell` (corner level, no images), per cell "
        f"{seeds}, {n_poses} reachable views, {PIXEL_NOISE_PX:g} px corner noise, "
        f"DH error per robot {1e3 * noise.dh_length_sigma_m:g} mm per length and "
        f"{np.rad2deg(noise.dh_angle_sigma_rad):.3f} deg per angle, repeatability "
        f"{1e3 * noise.repeatability_trans_sigma_m:.3f} mm / "
        f"{np.rad2deg(noise.repeatability_rot_sigma_rad):.5f} deg per axis. Errors against the "
        "mount the data determine. Solver: `prepare_frames` + `fit_prepared` with default options "
        "(what `handeye solve` runs), with the joint positions and nominal arm model (kinematic "
        "calibration, `kinematics=auto`) and without them. CRB, computed here and not with "
        "the estimator's information code: the mount block of the inverse Fisher information "
        "of the pixels, from a central finite-difference Jacobian of the camera's `project` of "
        "every corner through the true arm's forward kinematics, with the DH table, the mount "
        "and the target pose as parameters and each move's repeatability error (6 per frame, "
        "prior N(0, repeatability) per axis, as the simulator draws it) as nuisance "
        f"parameters; {PIXEL_NOISE_PX:g} px white pixel noise; no prior on the DH table. DH "
        "entries whose Jacobian column lies in the span of the mount's, the target's and "
        "those kept before it (the constant base and tool parts, and exact trade-offs such as "
        "parallel axes) are held at their true values. Joints are reported without error in "
        "these cells (encoder noise 0). Sizes are RSS (error `|t^ - t|`, rotation angle; sigma "
        "`sqrt(trace)` of the covariance block); RMS over seeds. Coverage: share of the seeds "
        f"run with error <= {COVERAGE_K:g} x reported sigma (a failed solve counts as a miss); "
        "z: error / reported sigma (RMS about 1 = honest, > 1 = overconfident). Rows "
        f'"held out": seeds from {HELDOUT_START}, which no test uses (seed 0 is a test\'s).',
        "",
        "## With joint positions (kinematic calibration)",
        "",
        "| cell | seeds solved / run | RMS err mm | RMS err deg | RMS CRB mm | RMS CRB deg | "
        "err / CRB trans, rot | coverage trans, rot | RMS z trans, rot | kinematics chosen | "
        "mean solve s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    for name, s in summaries.items():
        j = s["joints"]
        lines.append(
            f"| {name} | {j['ok']} / {s['run']} | {_mm(j['trans'])} | {_deg(j['rot'])} | "
            f"{_mm(s['crb_trans'])} | {_deg(s['crb_rot'])} | "
            f"{j['crb_ratio_trans']:.2f}, {j['crb_ratio_rot']:.2f} | "
            f"{_pct(j['cover_trans'])}, {_pct(j['cover_rot'])} | "
            f"{j['z_trans']:.2f}, {j['z_rot']:.2f} | {_counts(j['kinematics'])} | "
            f"{j['time_mean']:.1f} |"
        )
    lines += [
        "",
        "## Without joint positions (robot poses only), and the closed forms",
        "",
        "Best closed form: the OpenCV method with the lowest RMS translation error over the "
        "seeds (the same frames; methods flagged by the consensus check left out).",
        "",
        "| cell | seeds solved / run | RMS err mm | RMS err deg | RMS sigma mm | RMS sigma deg | "
        "coverage trans, rot | RMS z trans, rot | err / CRB trans, rot | mean solve s | "
        "best closed form: RMS mm, deg |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for name, s in summaries.items():
        p = s["plain"]
        if s["closed"]:
            t, r, method, n = s["closed"][0]
            best = f"{method} ({n} seeds): {_mm(t)}, {_deg(r)}"
        else:
            best = "-"
        lines.append(
            f"| {name} | {p['ok']} / {s['run']} | {_mm(p['trans'])} | {_deg(p['rot'])} | "
            f"{_mm(p['sig_trans'])} | {_deg(p['sig_rot'])} | "
            f"{_pct(p['cover_trans'])}, {_pct(p['cover_rot'])} | "
            f"{p['z_trans']:.2f}, {p['z_rot']:.2f} | "
            f"{p['crb_ratio_trans']:.2f}, {p['crb_ratio_rot']:.2f} | {p['time_mean']:.1f} | {best} |"
        )
    peer_name = (
        f"`{peer.PEER_DISTRIBUTION}` {peer.version()}"
        if peer.available()
        else f"`{peer.PEER_DISTRIBUTION}` (not installed)"
    )
    lines += [
        "",
        "## Peer vision-calibration on the same scenes",
        "",
        f"Peer {peer_name} (calibration-rs bindings, `run_single_cam_handeye` through "
        "`benchmarks/peer_vision_calibration.py`) on each seed's reported robot poses and "
        "detections, scored against the same determined mount. It always calibrates the "
        "intrinsics itself (no switch to hold them) and estimates per-view robot-pose "
        "corrections under its default priors (0.5 deg, 1 mm per axis); it has no joint or "
        "kinematic model, so its counterpart is handeye without joint positions (repeated "
        "here; handeye holds the given intrinsics). Peer time: its call alone; handeye's: "
        "`fit_prepared`. Max |dK|: the peer's largest fx, fy, cx, cy offset from the true "
        "camera. A seed the peer cannot run or raises on counts as a failure.",
        "",
        "| cell | peer solved / run | peer RMS err mm | peer RMS err deg | peer mean s | "
        "peer failures | peer mean reproj px | peer RMS max abs dK px | "
        "handeye without joints RMS mm, deg | handeye with joints RMS mm, deg |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for name, s in summaries.items():
        q, p, j = s["peer"], s["plain"], s["joints"]
        lines.append(
            f"| {name} | {q['ok']} / {s['run']} | {_mm(q['trans'])} | {_deg(q['rot'])} | "
            f"{q['time_mean']:.3f} | {q['failed']} | {q['reproj']:.4f} | {q['dk']:.3f} | "
            f"{_mm(p['trans'])}, {_deg(p['rot'])} | {_mm(j['trans'])}, {_deg(j['rot'])} |"
        )
    lines += ["", "## Criteria (issue 10)", ""]
    for name, s in summaries.items():
        j, p = s["joints"], s["plain"]
        lo, hi = Z_RANGE
        lines += [
            f"{name}:",
            "",
            _check(
                j["trans"] <= MAX_RMS_TRANS_M and j["failed"] == 0,
                f"with joints RMS translation <= {1e3 * MAX_RMS_TRANS_M:g} mm: "
                f"{_mm(j['trans'])} mm ({j['failed']} failed)",
            ),
            _check(
                j["rot"] <= MAX_RMS_ROT_RAD and j["failed"] == 0,
                f"with joints RMS rotation <= {np.rad2deg(MAX_RMS_ROT_RAD):g} deg: "
                f"{_deg(j['rot'])} deg",
            ),
            _check(
                j["crb_ratio_trans"] <= MAX_CRB_RATIO,
                f"with joints translation <= {MAX_CRB_RATIO:g} x CRB: {j['crb_ratio_trans']:.2f} x",
            ),
            _check(
                j["crb_ratio_rot"] <= MAX_CRB_RATIO,
                f"with joints rotation <= {MAX_CRB_RATIO:g} x CRB: {j['crb_ratio_rot']:.2f} x",
            ),
            _check(
                p["cover_trans"] >= MIN_COVERAGE and p["cover_rot"] >= MIN_COVERAGE,
                f"without joints |err| <= {COVERAGE_K:g} sigma in >= {_pct(MIN_COVERAGE)} of "
                f"seeds: translation {_pct(p['cover_trans'])}, rotation {_pct(p['cover_rot'])}",
            ),
            _check(
                lo <= p["z_trans"] <= hi and lo <= p["z_rot"] <= hi,
                f"without joints RMS(err / sigma) in [{lo:g}, {hi:g}]: translation "
                f"{p['z_trans']:.2f}, rotation {p['z_rot']:.2f}",
            ),
            "",
        ]
    lines += ["## Notes", ""]
    for name, s in summaries.items():
        j, p = s["joints"], s["plain"]
        note = (
            f"- {name}: identifiable DH corrections {s['n_free']}; robot-noise models with "
            f"joints {_counts(j['robot_model'])}, without {_counts(p['robot_model'])}; frames "
            f"rejected with joints {j['rejected']}, without {p['rejected']}; solve time max "
            f"{j['time_max']:.1f} s with joints, mean {p['time_mean']:.1f} s without"
        )
        if s["skipped"]:
            note += f"; seeds skipped (too few reachable views): {s['skipped']}"
        if s["crb_failed"]:
            note += f"; CRB failed on {s['crb_failed']} seeds"
        pt, pr = s["package_ratio"]
        note += (
            f"; cross-check of the bound: the estimator's own information code "
            f"(`ChainAt.reduced_information`, its weak DH priors included) gives RMS "
            f"{pt:.3f} x (translation), {pr:.3f} x (rotation) this bound, the same free DH "
            f"set in {s['same_free']}/{s['package_compared']} seeds; the bound's model "
            f"reproduces the detections to RMS {s['residual_px']:.4f} px (pixel noise "
            f"{PIXEL_NOISE_PX:g} px)"
        )
        if s["closed_failed"]:
            note += f"; closed forms flagged or failed: {_counts(s['closed_failed'])}"
        lines.append(note)
        for mode in MODES:
            for failure in s[mode]["failures"]:
                lines.append(f"  - {mode} failed, {failure}")
        for failure in s["peer"]["failures"]:
            lines.append(f"  - peer failed, {failure}")
    return "\n".join(lines)


def _run(
    tasks: list[tuple[str, int, str]],
    n_poses: int,
    workers: int,
    tick: Callable[[dict[str, Any]], None],
) -> None:
    if workers <= 1:
        _start_worker()
        for cell_name, seed, group in tasks:
            tick(run_seed(cell_name, seed, n_poses, group))
        return
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
    ) as pool:
        futures = [
            pool.submit(run_seed, cell_name, seed, n_poses, group)
            for cell_name, seed, group in tasks
        ]
        for future in as_completed(futures):
            tick(future.result())


def _seed_range(first: int, count: int) -> str:
    return f"seeds {first}-{first + count - 1}" if count > 1 else f"seed {first}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="scenes per cell (default 20)")
    parser.add_argument(
        "--heldout-seeds",
        type=int,
        default=20,
        help=f"held-out scenes per cell, seeds {HELDOUT_START}.. (default 20; 0: none)",
    )
    parser.add_argument("--poses", type=int, default=20, help="views per scene (default 20)")
    parser.add_argument(
        "--cells", default=",".join(CELLS), help=f"comma-separated, of {', '.join(CELLS)}"
    )
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    parser.add_argument(
        "--no-write",
        action="store_true",
        help=f"print only (default: also write {RESULTS.relative_to(ROOT)})",
    )
    parser.add_argument("--out", type=Path, default=RESULTS, help="section to write")
    args = parser.parse_args()
    cells = [c for c in args.cells.split(",") if c]
    unknown = [c for c in cells if c not in CELLS]
    if unknown:
        parser.error(f"--cells: unknown {unknown}; expected some of {list(CELLS)}")
    logging.disable(logging.WARNING)
    started = time.perf_counter()
    groups = [(_seed_range(0, args.seeds), range(args.seeds))]
    if args.heldout_seeds > 0:
        groups.append(
            (
                _seed_range(HELDOUT_START, args.heldout_seeds) + ", held out",
                range(HELDOUT_START, HELDOUT_START + args.heldout_seeds),
            )
        )
    labels = [f"{c} ({g})" for c in cells for g, _ in groups]
    tasks = [(c, seed, g) for c in cells for g, seeds in groups for seed in seeds]
    rows: dict[str, list[dict[str, Any]]] = {label: [] for label in labels}

    def tick(row: dict[str, Any]) -> None:
        rows[f"{row['cell']} ({row['group']})"].append(row)
        done = sum(len(v) for v in rows.values())
        print(_progress(row, done, len(tasks)), file=sys.stderr, flush=True)

    _run(tasks, args.poses, args.workers, tick)
    summaries = {label: summarise(rows[label]) for label in labels}
    command = (
        f".venv/bin/python benchmarks/bench_kinematics.py --seeds {args.seeds} --heldout-seeds "
        f"{args.heldout_seeds} --poses {args.poses} --cells {','.join(cells)} --workers "
        f"{args.workers}"
    )
    if args.out.resolve() != RESULTS.resolve():
        command += f" --out {args.out}"
    text = report(
        summaries,
        command=command,
        wall=time.perf_counter() - started,
        n_poses=args.poses,
        seeds=" and, held out, ".join(g.removesuffix(", held out") for g, _ in groups),
    )
    print(text)
    if not args.no_write:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
