"""Calibrations the report tests render: Tabb (eye-in-hand, real images, one rejected frame),
industrial_calibration (eye-to-hand, real images) and a synthetic eye-to-hand set of corners.

Not a test module: the report tests import it (pytest puts this folder on sys.path).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from handeye.calibration import calibrate_prepared
from handeye.calibration.prepare import PreparedFrames, prepare_dataset
from handeye.choices import Setup
from handeye.data import Dataset, Frame
from handeye.files import jsonable
from handeye.io.importers import import_dataset
from handeye.io.results import calibration_document
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.targets import target_from_dict
from helpers import shared_data

TABB_FRAMES = 12
"""Tabb frames used (plus one blank image that the detector must reject)."""
TABB_STRIDE = 5
"""Every 5th Tabb frame: the first dozen in a row rotate about one axis only (degenerate)."""

NETWORK_REFERENCE = re.compile(
    r"""(?:\b(?:src|href|xlink:href|action|poster|data)\s*=\s*["']?\s*(?:https?:)?//)"""
    r"""|(?:url\(\s*["']?\s*(?:https?:)?//)|(?:@import)""",
    re.IGNORECASE,
)
"""Attributes or CSS that would make the browser fetch something."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Case:
    """A solved data set: what `render_report` takes."""

    dataset: Dataset
    prepared: PreparedFrames
    document: dict[str, Any]


def solve_case(dataset: Dataset) -> Case:
    """Detect, solve and build the JSON result document (as `handeye solve --json`)."""
    prepared = prepare_dataset(dataset)
    cal = calibrate_prepared(prepared)
    root = str(dataset.root) if dataset.root is not None else None
    document = jsonable(calibration_document(cal, dataset=root))
    return Case(dataset=dataset, prepared=prepared, document=document)


def tabb_dataset(folder: Path) -> Dataset:
    """TABB_FRAMES frames of Tabb's ds1 (every TABB_STRIDE-th) plus a blank image (rejected)."""
    full = import_dataset("tabb", shared_data("tabb_rwhec_ds1"), folder / "tabb")
    blank = folder / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640, 3), 128, np.uint8))
    picked = full.frames[::TABB_STRIDE][:TABB_FRAMES]
    extra = Frame(base_T_flange=full.frames[1].base_T_flange, image=str(blank))
    return dataclasses.replace(full, frames=(*picked, extra))


def industrial_dataset(folder: Path) -> Dataset:
    """The industrial_calibration ChArUco eye-to-hand set (16 real frames)."""
    source = shared_data("industrial_calibration_charuco_eye_to_hand") / "cal_data.yaml"
    return import_dataset("industrial-calibration", source, folder / "industrial")


def synthetic_eye_to_hand(rng: np.random.Generator) -> Dataset:
    """Eye-to-hand corners-only data set (no images) from the simulator."""
    scene = make_scene(SceneConfig(setup=Setup.EYE_TO_HAND, n_frames=10), rng=rng)
    frames = tuple(
        Frame(base_T_flange=pose, corners=det)
        for pose, det in zip(scene.base_T_flange, scene.detections, strict=True)
    )
    return Dataset(
        setup=Setup.EYE_TO_HAND,
        target=target_from_dict(scene.target_dict),
        camera=scene.camera,
        frames=frames,
    )


def mount_translation_text(document: dict[str, Any], setup: Setup) -> list[str]:
    """The mount's translation as the report prints it (millimetres, 2 decimals)."""
    matrix = np.asarray(document[setup.mount_name])
    return [f"{1000.0 * v:.2f}" for v in matrix[:3, 3]]
