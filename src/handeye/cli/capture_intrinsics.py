"""`handeye capture-intrinsics`: capture chessboard images on a Viam machine and calibrate.

The viam-labs/opencv camera-calibration script as a command: take `--num-images` pictures
with the machine's camera (asking before each, so that the board can be moved; `--yes`
takes them back to back), save them as JPEG (quality 95) to
`calibration_images_<time>/image_NNN.jpg`, send them to the camera calibration service's
`calibrate_camera` and print the intrinsics, including a `camera_intrinsics` block to paste
into a pose tracker's configuration. `--from-dir DIR` sends saved images instead. Images
already in `--out-dir` are kept: new ones are numbered after them (only this run's are sent).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any

EPILOG = """examples:
  handeye capture-intrinsics --camera-name cam --service-name camera-calibration
  handeye capture-intrinsics --service-name camera-calibration --from-dir calibration_images_20250101_120000/
"""

MIN_IMAGES = 3
DEFAULT_NUM_IMAGES = 10
JPEG_QUALITY = 95
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")


def add_parser(subparsers: Any) -> None:
    """Register the `capture-intrinsics` subcommand."""
    from handeye.cli.flags import add_command

    parser = add_command(
        subparsers,
        "capture-intrinsics",
        help="capture chessboard images on a Viam machine and calibrate the camera",
        description=(
            "Capture chessboard images with a Viam camera (or take them from a folder) and "
            "calibrate the camera with the module's camera_calibration service. The connection "
            "comes from VIAM_MACHINE_ADDRESS, VIAM_MACHINE_API_KEY_ID, VIAM_MACHINE_API_KEY or "
            "a .env file."
        ),
        epilog=EPILOG,
    )
    parser.add_argument("--camera-name", help="camera to capture with (not with --from-dir)")
    parser.add_argument(
        "--service-name", required=True, help="the handeye:calibration:camera_calibration service"
    )
    parser.add_argument(
        "--num-images",
        type=int,
        default=DEFAULT_NUM_IMAGES,
        help=f"images to capture (>= {MIN_IMAGES}, default %(default)s)",
    )
    parser.add_argument(
        "--from-dir", type=Path, metavar="DIR", help="send the JPEG/PNG images of DIR instead"
    )
    parser.add_argument(
        "--out-dir",
        type=Path,
        metavar="DIR",
        help="where captured images go (default calibration_images_<time>)",
    )
    parser.add_argument("--yes", action="store_true", help="do not ask before each capture")
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    from handeye.errors import InvalidInputError

    if args.from_dir is None and not args.camera_name:
        msg = "--camera-name: expected the camera to capture with (or --from-dir DIR), got none"
        raise InvalidInputError(msg)
    if args.from_dir is not None and args.camera_name:
        msg = f"--from-dir: sends saved images; expected no --camera-name, got {args.camera_name!r}"
        raise InvalidInputError(msg)
    if args.num_images < MIN_IMAGES:
        msg = f"--num-images: expected >= {MIN_IMAGES}, got {args.num_images}"
        raise InvalidInputError(msg)


def _saved_images(folder: Path) -> list[bytes]:
    from handeye.errors import InvalidInputError

    if not folder.is_dir():
        msg = f"--from-dir: expected a folder of images, got {folder}"
        raise InvalidInputError(msg)
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if len(files) < MIN_IMAGES:
        msg = f"--from-dir: expected >= {MIN_IMAGES} JPEG/PNG images in {folder}, got {len(files)}"
        raise InvalidInputError(msg)
    return [p.read_bytes() for p in files]


async def _capture(camera: Any, args: argparse.Namespace, folder: Path) -> list[bytes]:
    import cv2

    from handeye.errors import InvalidInputError
    from handeye.viam.camera import capture_image

    folder.mkdir(parents=True, exist_ok=True)
    # Never overwrite: a second run into the same folder numbers its images after the first's.
    taken = [
        int(m.group(1))
        for p in folder.iterdir()
        if (m := re.fullmatch(r"image_(\d+)\.jpg", p.name)) is not None
    ]
    first = max(taken, default=0)
    shots: list[bytes] = []
    for index in range(1, args.num_images + 1):
        if not args.yes:
            input(
                f"Move the chessboard, then press Enter to capture image {index}/{args.num_images}..."
            )
        captured = await capture_image(camera)
        ok, buffer = cv2.imencode(
            ".jpg", captured.image, [int(cv2.IMWRITE_JPEG_QUALITY), JPEG_QUALITY]
        )
        if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
            msg = "JPEG encoding of the captured image failed"
            raise InvalidInputError(msg)
        data = buffer.tobytes()
        (folder / f"image_{first + index:03d}.jpg").write_bytes(data)
        shots.append(data)
        sys.stderr.write(f"captured image {index}/{args.num_images}\n")
    return shots


async def _session(args: argparse.Namespace, folder: Path) -> dict[str, Any]:
    import base64

    from viam.components.camera import Camera
    from viam.services.generic import Generic

    from handeye.viam.client.connection import connect, connection_from_env

    machine = await connect(connection_from_env(search=(Path.cwd(),)))
    try:
        if args.from_dir is not None:
            images = _saved_images(args.from_dir)
        else:
            images = await _capture(Camera.from_robot(machine, args.camera_name), args, folder)
        service = Generic.from_robot(machine, args.service_name)
        encoded: list[Any] = [base64.b64encode(data).decode("ascii") for data in images]
        reply = await service.do_command({"calibrate_camera": {"images": encoded}})
        return dict(reply)
    finally:
        await machine.close()


def intrinsics_block(reply: dict[str, Any]) -> dict[str, Any]:
    """The `camera_intrinsics` attribute of the pose trackers, from a calibration reply."""
    k = reply["camera_matrix"]
    d = reply["distortion_coefficients"]
    return {
        "K": {key: float(k[key]) for key in ("fx", "fy", "cx", "cy")},
        "dist": {key: float(d[key]) for key in ("k1", "k2", "k3", "p1", "p2")},
    }


def run(args: argparse.Namespace) -> int:
    """Capture (or load), calibrate through the service, print the intrinsics."""
    import asyncio
    import json
    from datetime import datetime

    from handeye.cli.output import print_json
    from handeye.errors import HandEyeError
    from handeye.files import check_output_folder

    _check(args)
    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    folder = args.out_dir if args.out_dir is not None else Path(f"calibration_images_{stamp}")
    if args.from_dir is None:
        check_output_folder(folder, name="--out-dir")
    reply = asyncio.run(_session(args, folder))
    if not reply.get("success"):
        msg = f"camera calibration failed: {reply.get('error', reply)}"
        raise HandEyeError(msg)
    document = {
        **reply,
        "camera_intrinsics": intrinsics_block(reply),
        "images_dir": None if args.from_dir is not None else str(folder),
    }
    if args.json:
        print_json(document)
        return 0
    k, size = reply["camera_matrix"], reply["image_size"]
    out = sys.stdout
    out.write(
        f"calibrated from {reply['num_images']} images ({size['width']}x{size['height']}): "
        f"RMS {reply['rms_error']:.4f} px\n"
        f"fx {k['fx']:.3f}  fy {k['fy']:.3f}  cx {k['cx']:.3f}  cy {k['cy']:.3f}\n"
    )
    if document["images_dir"]:
        out.write(f"images saved in {folder}\n")
    out.write("pose tracker attribute:\n")
    out.write(json.dumps({"camera_intrinsics": document["camera_intrinsics"]}, indent=2) + "\n")
    return 0


__all__ = ["add_parser", "intrinsics_block", "run"]
