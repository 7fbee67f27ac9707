"""The `run_calibration` reply: what `handeye solve` gives, in the module's keys, with no nulls.

The reply (also `calibration.json` in the session folder) keeps the reference module's keys
and adds the solve's: `std`, `noise`, `robot_error_field` (the robot error nearby poses share,
"not estimated" where not modelled), `target_scale` (the target's size the robot's motion
measures and the one the mount used, "not estimated" where undetermined), `robot_calibration` (the arm's kinematic corrections,
their std, the chosen set and the held-out scores behind it), `motion_class`, `unobservable`,
`time_offset` (when the data set has one), `goal`, `verdict` and `diagnosis`.

viam-sdk's `struct_to_dict` reads a Struct null as 0, so a value that is not a number is an
explicit string (`EXPLICIT`), never a null: a client that does arithmetic on it fails instead
of reading 0. The fixes the solver writes for the CLI (`--prior NAME=VALUE+-STD`, `--solver
bundle`) are given in the attribute syntax (`attribute_syntax`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from typing import Any

from handeye.calibration import Calibration
from handeye.files import jsonable
from handeye.io.quality_json import residuals_to_dict
from handeye.io.results import calibration_document
from handeye.io.viam import viam_frame
from handeye.session import SessionResult
from handeye.session.stopping import SigmaStopRule, goal_report
from handeye.solvers.bundle import BundleResult

UNDETERMINED = "undetermined"
"""A std the data leave open (the value is held by a gauge, not measured)."""
ESTIMATED = "estimated"
"""A noise option not given: the solver estimates it from the data."""
NO_GOAL = "no goal"
"""A `stop_when` axis that was not given."""
NOT_ESTIMATED = "not estimated"
"""A kinematic parameter kept at its nominal value (its std)."""
INFINITE = "infinite"
"""A diversity measure of a singular pose set (condition number, axis density)."""
NONE = "none"
"""Any other value the solve leaves empty."""

EXPLICIT = (UNDETERMINED, ESTIMATED, NO_GOAL, NOT_ESTIMATED, INFINITE, NONE)
"""Every string that stands for a value that is not a number."""

_CLI_PRIOR = re.compile(r"--prior (\S+?=VALUE\+-STD)")
_CLI_SOLVER = re.compile(r"--solver ([a-z-]+)")


def attribute_syntax(text: str) -> str:
    """Write the CLI's `--prior NAME=VALUE+-STD` and `--solver X` as the module's attributes."""
    text = _CLI_PRIOR.sub(r'"priors": ["\1"]', text)
    return _CLI_SOLVER.sub(r'"solver": "\1"', text)


def _strings(value: Any, change: Callable[[str], str]) -> Any:
    """`value` with `change` applied to every string in it."""
    if isinstance(value, str):
        return change(value)
    if isinstance(value, Mapping):
        return {k: _strings(v, change) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strings(v, change) for v in value]
    return value


def _or(value: Any, word: str) -> Any:
    return word if value is None else value


def without_nulls(value: Any, word: str = NONE) -> Any:
    """`value` with every None (also in lists and dicts) replaced by `word`."""
    if isinstance(value, Mapping):
        return {k: without_nulls(v, word) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [without_nulls(v, word) for v in value]
    return _or(value, word)


def diversity_reply(report: Mapping[str, Any]) -> dict[str, Any]:
    """A pose-diversity dict with `INFINITE` for the measures of a singular set (JSON null)."""
    return {k: without_nulls(v, INFINITE) for k, v in report.items()}


def _std(doc: Mapping[str, Any]) -> dict[str, Any]:
    """`std` in mm / deg; an axis the data leave open reads `UNDETERMINED`, see `determined`."""
    std = doc["std"]
    return {
        "translation_mm": [_or(v, UNDETERMINED) for v in std["translation_mm"]],
        "rotation_deg": [_or(v, UNDETERMINED) for v in std["rotation_deg"]],
        "determined": {
            "translation": [v is not None for v in std["translation_mm"]],
            "rotation": [v is not None for v in std["rotation_deg"]],
        },
    }


def _options(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The options solved with; a noise option not given reads `ESTIMATED`."""
    noise_keys = ("robot_noise_mm", "robot_noise_deg", "pixel_noise_px")
    return {k: _or(v, ESTIMATED) if k in noise_keys else v for k, v in doc["options"].items()}


def _robot_calibration(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The kinematic corrections; a joint offset kept nominal has the std `NOT_ESTIMATED`."""
    block = dict(doc["robot_calibration"])
    block["std_rad"] = [_or(v, NOT_ESTIMATED) for v in block["std_rad"]]
    return block


def _refinement(cal: Calibration, doc: Mapping[str, Any]) -> dict[str, Any]:
    """The reference module's `refinement`; the bundle adds its noise model and rejections.

    The noise model is `robot_noise_model` (`estimated`, `exact`, ...), so that it cannot be
    read as the arm's `robot_model`.
    """
    refinement = dict(doc["refinement"])
    if isinstance(cal.refinement, BundleResult):
        refinement["robot_noise_model"] = cal.refinement.robot_model.value
        refinement["rejected_pose_indices"] = [i + 1 for i in cal.refinement.rejected_frames]
    return refinement


def _goal(rule: SigmaStopRule, capture: SessionResult, cal: Calibration) -> dict[str, Any]:
    """The `stop_when` block; an axis without a goal reads `NO_GOAL`."""
    report = goal_report(rule.goal, capture.goal_check, cal, len(capture.frames))
    for key in ("translation_m", "rotation_rad"):
        if key in report:  # a sigma goal's
            report[key] = _or(report[key], NO_GOAL)
    return report


def _solve_blocks(cal: Calibration, doc: Mapping[str, Any]) -> dict[str, Any]:
    """What the solve adds to the reference module's reply (the result document's blocks)."""
    out: dict[str, Any] = {}
    if "refinement" in doc:
        out["refinement"] = _refinement(cal, doc)
    if "std" in doc:
        out["std"] = _std(doc)
    if "noise" in doc:
        out["noise"] = doc["noise"]
    if "robot_error_field" in doc:
        out["robot_error_field"] = without_nulls(doc["robot_error_field"], NOT_ESTIMATED)
    if "target_scale" in doc:
        out["target_scale"] = without_nulls(doc["target_scale"], NOT_ESTIMATED)
    if "robot_calibration" in doc:
        out["robot_calibration"] = _robot_calibration(doc)
    out["motion_class"] = doc["motion_class"]
    out["unobservable"] = doc["unobservable"]
    if "time_offset" in doc:
        offset = doc["time_offset"]
        out["time_offset"] = {
            "seconds": offset["seconds"],
            "std_seconds": _or(offset["std_seconds"], UNDETERMINED),
        }
    out["options"] = _options(doc)
    return out


def run_reply(
    *,
    cal: Calibration,
    capture: SessionResult,
    parent: str,
    solver: str,
    method: str,
    calibration_type: str,
    stop_rule: SigmaStopRule | None,
    auto_sampling: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """The `run_calibration` reply (plain JSON, no null; see the module docstring).

    Args:
        cal: The calibration of the session.
        capture: The capture it was solved from.
        parent: The `frame`'s parent (the arm, or its `_origin` for eye-to-hand).
        solver: The configured solver.
        method: The configured method (OpenCV constant name).
        calibration_type: `eye-in-hand` or `eye-to-hand`.
        stop_rule: The `stop_when` rule, if any.
        auto_sampling: The `auto_sampling` block (auto mode), else None.
    """
    doc = calibration_document(cal, dataset=str(capture.folder))
    reply: dict[str, Any] = {
        "frame": viam_frame(cal.mount, parent=parent),
        "residuals": residuals_to_dict(cal.residuals),
        "solver": solver,
    }
    blocks = _solve_blocks(cal, doc)
    if "refinement" in blocks:
        reply["refinement"] = blocks.pop("refinement")
    if auto_sampling is not None:
        reply["auto_sampling"] = dict(auto_sampling)
    reply.update(blocks)
    reply["session_dir"] = str(capture.folder)
    reply["calibration_type"] = calibration_type
    reply["method"] = method
    reply["n_poses_used"] = cal.prepared.n_used
    reply["skipped"] = _skipped(capture)
    if stop_rule is not None:
        reply["goal"] = _goal(stop_rule, capture, cal)
    reply["verdict"] = doc["verdict"]
    reply["diagnosis"] = doc["diagnosis"]
    reply["warnings"] = list(cal.warnings)
    return without_nulls(_strings(jsonable(reply), attribute_syntax))  # type: ignore[no-any-return]


def _skipped(capture: SessionResult) -> list[dict[str, Any]]:
    return [
        {"position": a.plan_index + 1, "reason": a.reason.value, "detail": a.detail}
        for a in capture.skipped
        if a.reason is not None
    ]


__all__ = [
    "ESTIMATED",
    "EXPLICIT",
    "INFINITE",
    "NONE",
    "NOT_ESTIMATED",
    "NO_GOAL",
    "UNDETERMINED",
    "attribute_syntax",
    "diversity_reply",
    "run_reply",
    "without_nulls",
]
