"""Adapter that runs the peer library `vision-calibration` on handeye's own detections.

Peer: `vision-calibration` 0.9.0 (Python bindings of calibration-rs, MIT, Rust extension,
no runtime dependencies; pinned in constraints.txt, installed by the `bench` extra). Imported lazily: `available()`
is False when it is not installed, and nothing else in handeye depends on it.

Peer function called: `vision_calibration.run_single_cam_handeye(SingleCamHandeyeDataset,
SingleCamHandeyeCalibrationConfig)`, its single-camera hand-eye pipeline. In 0.9.0 that
pipeline always calibrates the camera itself: Zhang's linear init plus a Brown-Conrady fit,
a planar bundle adjustment, a Tsai-Lenz style linear hand-eye init, then one joint
adjustment of intrinsics (fx, fy, cx, cy, k1, k2, p1, p2 free; k3 held at its init value,
zero unless `fix_k3` is off), hand-eye, target pose and, by default, per-view robot-pose
corrections with zero-mean Gaussian priors (0.5 deg, 1 mm per axis; the first view's
correction is held at zero). It takes no intrinsics as input and has no switch to hold them
fixed (its rig variant, which accepts an intrinsics seed, needs at least two cameras).

Peer conventions, as used here:
    * Every pose is `a_se3_b`, mapping points from frame b to frame a (same as handeye's
      `a_T_b`); rotation a unit quaternion (x, y, z, w), translation in metres. Object points
      in metres, pixels in the OpenCV convention (pixel (0, 0) is the centre of the first
      pixel; K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]); distortion is OpenCV's 5-term
      Brown-Conrady model, reported per name (k1, k2, k3, p1, p2).
    * Per view it takes `base_se3_gripper` (the gripper pose in the robot base), the 3D
      target points and their pixels.
    * "EyeInHand" returns `gripper_se3_camera` and `base_se3_target`; "EyeToHand" returns
      `camera_se3_base` and `gripper_se3_target`.
    * `robot_deltas[i] = [rx, ry, rz, tx, ty, tz]` corrects view i on the left, in the base
      frame: `base_se3_gripper_corrected = D_i @ base_se3_gripper`, where D_i has rotation
      `rotvec (rx, ry, rz)` and translation `(tx, ty, tz)`.

Mapping from handeye: gripper = flange, so `base_T_flange` goes in unchanged as
`base_se3_gripper`. Eye-in-hand: `mount = flange_T_camera = gripper_se3_camera`,
`target = base_T_target = base_se3_target`. Eye-to-hand: `mount = base_T_camera =
inverse(camera_se3_base)`, `target = flange_T_target = gripper_se3_target`.

Run the self-check: .venv/bin/python benchmarks/peer_vision_calibration.py
"""

from __future__ import annotations

import importlib
import importlib.metadata
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from handeye.geometry import Pose

PEER_DISTRIBUTION = "vision-calibration"
PEER_MODULE = "vision_calibration"
SETUP_MODES = {"eye-in-hand": "EyeInHand", "eye-to-hand": "EyeToHand"}
MIN_VIEWS = 3
MIN_POINTS = 4


class PeerUnsupportedError(NotImplementedError):
    """The peer cannot run the requested configuration."""


def _peer() -> Any:
    return importlib.import_module(PEER_MODULE)


def available() -> bool:
    """Return True when the peer library imports."""
    try:
        _peer()
    except ImportError:
        return False
    return True


def version() -> str:
    """Return the installed peer version (the native library's own version string)."""
    try:
        return str(_peer().__version__)
    except ImportError:
        return importlib.metadata.version(PEER_DISTRIBUTION)


def _setup_name(setup: Any) -> str:
    name = str(getattr(setup, "value", setup))
    if name not in SETUP_MODES:
        msg = f"vision-calibration peer: setup expected one of {sorted(SETUP_MODES)}, got {setup!r}"
        raise PeerUnsupportedError(msg)
    return name


def _check_inputs(
    base_T_flange: Sequence[np.ndarray],
    object_points: Sequence[np.ndarray],
    pixels: Sequence[np.ndarray],
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    n = len(base_T_flange)
    if not len(object_points) == len(pixels) == n:
        msg = (
            "vision-calibration peer: expected one robot pose, one object-point array and one "
            f"pixel array per view, got {n}, {len(object_points)} and {len(pixels)}"
        )
        raise ValueError(msg)
    if n < MIN_VIEWS:
        msg = f"vision-calibration peer: expected at least {MIN_VIEWS} views, got {n}"
        raise ValueError(msg)
    views = []
    for i, (pose, obj, pix) in enumerate(zip(base_T_flange, object_points, pixels, strict=True)):
        m = np.asarray(pose, dtype=np.float64)
        o = np.asarray(obj, dtype=np.float64).reshape(-1, 3)
        p = np.asarray(pix, dtype=np.float64).reshape(-1, 2)
        if m.shape != (4, 4):
            msg = f"vision-calibration peer: base_T_flange[{i}] expected 4x4, got {m.shape}"
            raise ValueError(msg)
        if len(o) != len(p) or len(o) < MIN_POINTS:
            msg = (
                f"vision-calibration peer: view {i} expected >= {MIN_POINTS} matching points, "
                f"got {len(o)} object points and {len(p)} pixels"
            )
            raise ValueError(msg)
        views.append((m, o, p))
    return views


def _to_peer_pose(vc: Any, matrix: np.ndarray) -> Any:
    pose = Pose.from_matrix(matrix)
    return vc.Pose(
        rotation_xyzw=tuple(float(v) for v in pose.quat_xyzw),
        translation_xyz=tuple(float(v) for v in pose.translation),
    )


def _from_peer_pose(pose: Any) -> np.ndarray:
    return Pose.from_quat_xyzw(pose.rotation_xyzw, pose.translation_xyz).as_matrix()


def _delta_matrix(delta: Sequence[float]) -> np.ndarray:
    return Pose.from_rotvec(np.asarray(delta[:3]), np.asarray(delta[3:])).as_matrix()


def _camera_dict(result_camera: Any, width: Any, height: Any) -> dict[str, Any]:
    k, d = result_camera.intrinsics, result_camera.distortion
    return {
        "fx": float(k.fx),
        "fy": float(k.fy),
        "cx": float(k.cx),
        "cy": float(k.cy),
        "skew": float(k.skew),
        "dist": [float(d.k1), float(d.k2), float(d.p1), float(d.p2), float(d.k3)],
        "width": width,
        "height": height,
    }


def solve_on_detections(
    setup: Any, base_T_flange: Sequence[Pose], detections: Sequence[Any], camera: Any
) -> dict[str, Any]:
    """`solve_peer` on handeye values: flange poses, `Detection`s and the `CameraModel`."""
    return solve_peer(
        str(getattr(setup, "value", setup)),
        [g.as_matrix() for g in base_T_flange],
        [d.object_points for d in detections],
        [d.pixels for d in detections],
        {
            "fx": camera.fx,
            "fy": camera.fy,
            "cx": camera.cx,
            "cy": camera.cy,
            "dist": camera.dist5.tolist(),
            "width": camera.width,
            "height": camera.height,
        },
        refine_intrinsics=True,
    )


def solve_peer(
    setup: str,
    base_T_flange: Sequence[np.ndarray],
    object_points: Sequence[np.ndarray],
    pixels: Sequence[np.ndarray],
    camera: dict[str, Any],
    refine_intrinsics: bool = False,
    *,
    refine_robot_poses: bool = True,
    robot_rot_sigma_rad: float | None = None,
    robot_trans_sigma_m: float | None = None,
    max_iters: int | None = None,
) -> dict[str, Any]:
    """Run the peer's single-camera hand-eye calibration on handeye-convention inputs.

    Args:
        setup: "eye-in-hand" or "eye-to-hand" (a handeye `Setup` works too).
        base_T_flange: Per-view flange pose in the robot base, 4x4, metres.
        object_points: Per-view target points in the target frame, (N, 3), metres.
        pixels: Per-view detected pixels matching `object_points`, (N, 2), OpenCV convention.
        camera: The camera handeye uses (fx, fy, cx, cy, dist, width, height). The peer does not
            take it as input; it is only compared with the peer's own estimate
            (`raw["intrinsics_delta"]`), and a non-zero k3 in it lets the peer's linear init
            estimate k3.
        refine_intrinsics: Must be True: the peer always estimates the intrinsics from the
            detections. False (fixed, given intrinsics) raises PeerUnsupportedError.
        refine_robot_poses: Let the peer estimate per-view robot-pose corrections (its default).
        robot_rot_sigma_rad: Prior sigma of those corrections per axis (peer default 0.5 deg).
        robot_trans_sigma_m: Likewise for translation (peer default 1 mm).
        max_iters: Solver iteration cap (peer default 50).

    Returns:
        `mount` (flange_T_camera or base_T_camera, 4x4), `target` (base_T_target or
        flange_T_target, 4x4), `seconds` (wall time of the peer call alone), `camera` (the
        peer's estimated intrinsics, dist in OpenCV order k1, k2, p1, p2, k3) and `raw`
        (reprojection errors, robot deltas and the corrected flange poses, the config sent).

    Raises:
        PeerUnsupportedError: For an unknown setup, or refine_intrinsics=False.
        ValueError: For inconsistent inputs.
    """
    name = _setup_name(setup)
    if not refine_intrinsics:
        msg = (
            "vision-calibration peer: cannot hold the intrinsics fixed; its single-camera "
            "hand-eye (run_single_cam_handeye) always calibrates them from the detections. "
            "Pass refine_intrinsics=True and compare with a handeye run that refines them too"
        )
        raise PeerUnsupportedError(msg)
    views = _check_inputs(base_T_flange, object_points, pixels)
    vc = _peer()

    dataset = vc.SingleCamHandeyeDataset(
        views=[
            vc.SingleCamHandeyeView(
                observation=vc.Observation(
                    points_3d=[tuple(p) for p in obj.tolist()],
                    points_2d=[tuple(p) for p in pix.tolist()],
                ),
                base_se3_gripper=_to_peer_pose(vc, pose),
            )
            for pose, obj, pix in views
        ]
    )
    config = vc.SingleCamHandeyeCalibrationConfig()
    config.handeye_init.handeye_mode = SETUP_MODES[name]
    dist = list(camera.get("dist", ())) + [0.0] * 5
    config.intrinsics.fix_k3 = float(dist[4]) == 0.0
    config.robot_poses.refine = bool(refine_robot_poses)
    if robot_rot_sigma_rad is not None:
        config.robot_poses.rot_sigma = float(robot_rot_sigma_rad)
    if robot_trans_sigma_m is not None:
        config.robot_poses.trans_sigma = float(robot_trans_sigma_m)
    if max_iters is not None:
        config.solver.max_iters = int(max_iters)

    t0 = time.perf_counter()
    result = vc.run_single_cam_handeye(dataset, config)
    seconds = time.perf_counter() - t0

    if name == "eye-in-hand":
        mount = _from_peer_pose(result.gripper_se3_camera)
        target = _from_peer_pose(result.base_se3_target)
    else:
        mount = np.linalg.inv(_from_peer_pose(result.camera_se3_base))
        target = _from_peer_pose(result.gripper_se3_target)

    deltas = None if result.robot_deltas is None else np.asarray(result.robot_deltas, float)
    corrected = (
        None
        if deltas is None
        else [_delta_matrix(d) @ pose for d, (pose, _, _) in zip(deltas, views, strict=True)]
    )
    estimated = _camera_dict(result.camera, camera.get("width"), camera.get("height"))
    given = [float(camera[key]) for key in ("fx", "fy", "cx", "cy")]
    return {
        "mount": mount,
        "target": target,
        "seconds": seconds,
        "camera": estimated,
        "raw": {
            "peer_version": version(),
            "function": "vision_calibration.run_single_cam_handeye",
            "handeye_mode": result.handeye_mode,
            "intrinsics_fixed": False,
            "intrinsics_delta": {
                key: estimated[key] - value
                for key, value in zip(("fx", "fy", "cx", "cy"), given, strict=True)
            },
            "mean_reproj_error_px": float(result.mean_reproj_error),
            "per_cam_reproj_errors_px": list(result.per_cam_reproj_errors),
            "robot_deltas": deltas,
            "base_T_flange_corrected": corrected,
            "config": config.to_payload(),
        },
    }


def _errors(estimate: np.ndarray, truth: Pose) -> tuple[float, float]:
    pose = Pose.from_matrix(estimate)
    return float(np.rad2deg(pose.rotation_angle_to(truth))), 1e3 * pose.translation_distance_to(
        truth
    )


def _self_check() -> None:
    from handeye.choices import Setup
    from handeye.sim.synthetic import SceneConfig, make_scene

    if not available():
        print(f"{PEER_DISTRIBUTION} is not installed")
        return
    print(f"{PEER_DISTRIBUTION} {version()}: run_single_cam_handeye, 15 frames, seed 1")
    # (label, pixel noise px, robot translation noise m, robot rotation noise rad)
    cases = (
        ("noise-free", 0.0, 0.0, 0.0),
        ("0.5 px + robot 0.2 mm / 0.35 mrad", 0.5, 2e-4, 3.5e-4),
    )
    for label, pixel_noise, trans_noise, rot_noise in cases:
        for setup in (Setup.EYE_IN_HAND, Setup.EYE_TO_HAND):
            config = SceneConfig(
                setup=setup,
                n_frames=15,
                pixel_noise_px=pixel_noise,
                robot_trans_noise_m=trans_noise,
                robot_rot_noise_rad=rot_noise,
            )
            scene = make_scene(config, rng=np.random.default_rng(1))
            cam = scene.camera
            out = solve_on_detections(setup, scene.base_T_flange, scene.detections, cam)
            mount_r, mount_t = _errors(out["mount"], scene.mount)
            target_r, target_t = _errors(out["target"], scene.target_pose)
            df = max(abs(v) for v in out["raw"]["intrinsics_delta"].values())
            print(
                f"  {label:34s} {setup.value:11s} mount {mount_r:.3e} deg {mount_t:.3e} mm | "
                f"target {target_r:.3e} deg {target_t:.3e} mm | max |dK| {df:.2e} px | "
                f"rms {out['raw']['mean_reproj_error_px']:.3f} px | {out['seconds'] * 1e3:.1f} ms"
            )


if __name__ == "__main__":
    _self_check()
