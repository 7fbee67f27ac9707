"""`handeye demo`: solve a synthetic scene with known truth and compare every solver with it."""

from __future__ import annotations

import argparse
import sys
from typing import Any

EPILOG = """examples:
  handeye demo
  handeye demo --setup eye-to-hand --n-poses 20 --seed 3
"""


def add_parser(subparsers: Any) -> None:
    """Register the `demo` subcommand."""
    parser = subparsers.add_parser(
        "demo",
        help="calibrate a synthetic scene with known truth",
        description=(
            "Generate a synthetic scene in memory (known camera mount, robot poses, target "
            "corners projected with noise), solve it with every method and print each "
            "method's error against the known truth."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--setup", default="eye-in-hand", choices=("eye-in-hand", "eye-to-hand"))
    parser.add_argument("--n-poses", type=int, default=15, help="robot poses (default 15)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--pixel-noise-px", type=float, default=0.5, help="corner noise sigma (default 0.5 px)"
    )
    parser.add_argument(
        "--robot-noise-mm", type=float, default=0.0, help="robot translation noise sigma, mm"
    )
    parser.add_argument(
        "--robot-noise-deg", type=float, default=0.0, help="robot rotation noise sigma, deg"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the synthetic demo and print the truth table."""
    import numpy as np

    from handeye.calibration import calibrate_prepared
    from handeye.cli._common import format_table
    from handeye.pipeline import prepare_frames
    from handeye.setup import Setup
    from handeye.synthetic import SceneConfig, make_scene
    from handeye.targets import Chessboard
    from handeye.units import m_from_mm, rad_from_deg

    setup = Setup.parse(args.setup)
    config = SceneConfig(
        setup=setup,
        n_frames=args.n_poses,
        pixel_noise_px=args.pixel_noise_px,
        robot_trans_noise_m=m_from_mm(args.robot_noise_mm),
        robot_rot_noise_rad=rad_from_deg(args.robot_noise_deg),
    )
    scene = make_scene(config, rng=np.random.default_rng(args.seed))
    target = Chessboard((config.board_cols, config.board_rows), config.square_size_m)
    prepared = prepare_frames(
        setup=setup,
        target=target,
        camera=scene.camera,
        base_T_flange=scene.base_T_flange,
        corners=scene.detections,
    )
    cal = calibrate_prepared(prepared, method="all")
    out = sys.stdout
    out.write(
        f"synthetic {setup.value} scene: {config.n_frames} robot poses, "
        f"{config.board_cols}x{config.board_rows} chessboard ({config.square_size_m * 1000:.0f} mm), "
        f"{scene.camera.width}x{scene.camera.height} camera, corner noise {config.pixel_noise_px} px, "
        f"robot noise {args.robot_noise_mm} mm / {args.robot_noise_deg} deg, seed {args.seed}\n"
    )
    t = scene.mount.translation * 1000.0
    out.write(
        f"true {setup.mount_name}: translation ({t[0]:.2f}, {t[1]:.2f}, {t[2]:.2f}) mm, "
        f"rotation {np.degrees(np.linalg.norm(scene.mount.rotvec)):.3f} deg\n\n"
    )
    rows = []
    for outcome in cal.comparison.outcomes:
        if outcome.result is None:
            rows.append([outcome.method.value, "-", "-", f"failed: {outcome.reason}"])
            continue
        mount = outcome.result.mount
        rot_err = np.degrees(mount.rotation_angle_to(scene.mount))
        trans_err = mount.translation_distance_to(scene.mount) * 1000.0
        note = f"failed: {outcome.reason}" if outcome.failed else ""
        rows.append([outcome.method.value, f"{rot_err:.4f}", f"{trans_err:.3f}", note])
    out.write(format_table(["method", "rotation error (deg)", "translation error (mm)", ""], rows))
    out.write("\n\n")
    out.write(f"verdict of the {cal.method.value if cal.method else ''} result: {cal.verdict}\n")
    out.write(
        "next: record your own robot poses and images into a data set "
        "(see README: data set format) and run `handeye solve DATASET`.\n"
    )
    return 0
