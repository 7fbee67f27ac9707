"""The arm-demos report: one URDF `<origin>` per method, the result's, and their agreement.

`urdf_report(document, optical_to_body=...)` turns a `handeye.result/1` document into the text
`handeye solve ... --urdf` prints: for each closed-form method a name line and its `<origin
xyz=".." rpy=".." />` tag, then the top-level result (the chosen solver's estimate, e.g. the
bundle solver's pose-only refinement), then how far the methods spread in millimetres and
degrees, with a warning past `AGREEMENT_TRANSLATION_M` / `AGREEMENT_ROTATION_RAD` (methods
that agree to a few millimetres and tenths of a degree indicate a sound data set).

Conventions:
    The tags give the mount (`flange_T_camera`, or `base_T_camera` eye-to-hand) in metres and
    URDF fixed-axis roll/pitch/yaw in radians. With `optical_to_body` the camera body frame
    (x forward, y left, z up) replaces the optical frame (`handeye.io.exporters.urdf.optical_to_body`);
    the spread is the same in both (a fixed rotation on the right preserves it).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from typing import Any

import numpy as np

from handeye._arrays import checked_mapping
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose, chordal_mean
from handeye.io.exporters.urdf import optical_to_body as to_body
from handeye.io.exporters.urdf import urdf_origin
from handeye.io.results import parse_result
from handeye.units import deg_from_rad, mm_from_m

AGREEMENT_TRANSLATION_M = 0.003
"""Methods further apart than this (largest pairwise translation difference) get a warning."""

AGREEMENT_ROTATION_RAD = float(np.deg2rad(0.3))
"""Methods further apart than this (largest pairwise rotation difference) get a warning."""

REFINING_SOLVERS = {
    "bundle": "bundle adjustment",
    "hybrid": "reprojection refinement",
    "reprojection": "reprojection refinement",
}
"""Solvers whose top-level result is a refinement, and how the report names it."""


def _mount(entry: Mapping[str, Any], key: str, where: str) -> Pose:
    try:
        return Pose.from_matrix(entry[key])
    except (InvalidInputError, ValueError, TypeError) as err:
        msg = f"{where}.{key}: {err}"
        raise InvalidInputError(msg) from None


def _pose_only(document: Mapping[str, Any]) -> bool:
    frames = document.get("frames")
    if not isinstance(frames, list) or not frames:
        return False
    return all(isinstance(f, Mapping) and f.get("kind") == "pose" for f in frames)


def _result_label(document: Mapping[str, Any]) -> str:
    solver = str(document.get("solver") or "")
    method = document.get("method")
    if solver in REFINING_SOLVERS:
        what = REFINING_SOLVERS[solver]
        if solver == "bundle" and _pose_only(document):
            what = "pose-only refinement"
        start = f", from {method}" if method else ""
        return f"{solver.upper()} ({what}{start}; the result)"
    if solver:
        return f"RESULT ({solver}, method {method or '-'})"
    return "RESULT"


def _spread(poses: list[Pose]) -> tuple[float, float]:
    """Largest pairwise translation (m) and rotation (rad) difference."""
    trans = 0.0
    rot = 0.0
    for a, b in itertools.combinations(poses, 2):
        trans = max(trans, a.translation_distance_to(b))
        rot = max(rot, a.rotation_angle_to(b))
    return trans, rot


def urdf_report(document: Mapping[str, Any], *, optical_to_body: bool) -> str:
    """Format a result document as URDF `<origin>` tags per method, plus the result's.

    Args:
        document: A `handeye.result/1` document (`handeye solve --json`).
        optical_to_body: Report the camera body frame instead of the optical frame.

    Returns:
        The text block: a header line, then per method a name line and its tag (a failed
        method gets its reason instead), then the result's, then the agreement line and a
        warning when the methods disagree.

    Raises:
        InvalidInputError: If the document is not a result document or a pose is malformed.
    """
    doc = parse_result(document, where="result")
    setup = doc.setup
    key = setup.mount_name

    def shown(pose: Pose) -> Pose:
        return to_body(pose) if optical_to_body else pose

    parent = "flange" if setup is Setup.EYE_IN_HAND else "base"
    child = "camera body frame" if optical_to_body else "camera optical frame"
    lines = [f"{key} as URDF <origin> ({parent} -> {child}; metres, radians):", ""]
    methods = checked_mapping(
        document.get("methods") or {}, where="result.methods", expected="an object keyed by method"
    )
    mounts: list[Pose] = []
    for name, entry in methods.items():
        lines.append(str(name).upper())
        if not isinstance(entry, Mapping) or key not in entry:
            reason = entry.get("reason") if isinstance(entry, Mapping) else None
            lines.append(f"(failed: {reason or 'no result'})")
        else:
            pose = _mount(entry, key, f"result.methods.{name}")
            mounts.append(pose)
            lines.append(urdf_origin(shown(pose)))
        lines.append("")
    lines.append(_result_label(document))
    lines.append(urdf_origin(shown(doc.mount)))
    lines.append("")
    if len(mounts) >= 2:
        trans, rot = _spread(mounts)
        lines.append(
            f"agreement: the {len(mounts)} methods agree within {mm_from_m(trans):.2f} mm and "
            f"{deg_from_rad(rot):.3f} deg (largest pairwise difference)"
        )
        mean = Pose(
            chordal_mean([m.rotation for m in mounts]),
            np.mean([m.translation for m in mounts], axis=0),
        )
        lines.append(
            f"result vs the methods' mean: {mm_from_m(doc.mount.translation_distance_to(mean)):.2f}"
            f" mm, {deg_from_rad(doc.mount.rotation_angle_to(mean)):.3f} deg"
        )
        if trans > AGREEMENT_TRANSLATION_M or rot > AGREEMENT_ROTATION_RAD:
            lines.append(
                f"warning: the methods disagree by {mm_from_m(trans):.2f} mm / "
                f"{deg_from_rad(rot):.3f} deg (more than {mm_from_m(AGREEMENT_TRANSLATION_M):.0f}"
                f" mm / {deg_from_rad(AGREEMENT_ROTATION_RAD):.1f} deg): collect more diverse "
                "samples (larger rotations about each axis, varied distance) and solve again"
            )
    else:
        lines.append(
            f"agreement: only {len(mounts)} method(s) produced a result; nothing to compare"
        )
    return "\n".join(lines) + "\n"


__all__ = ["AGREEMENT_ROTATION_RAD", "AGREEMENT_TRANSLATION_M", "REFINING_SOLVERS", "urdf_report"]
