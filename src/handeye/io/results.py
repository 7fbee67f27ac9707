"""Build the `handeye.result/1` JSON document from a `Calibration`.

Keys (a contract other tools read): `format`, `setup`, `solver` (made the result), `method`
(the closed-form method: the result of `opencv` / `robot-world`, the start of a refining
solver; `start_method` is set only then), `result` (a label such as `bundle` or
`PARK (opencv)`), `options` (what it ran with, `handeye.io.options` keys), the mount
(`flange_T_camera` or `base_T_camera`, 4x4 metres), the target pose (`base_T_target` or
`flange_T_target`), `camera`, `frames` (`index`, `used`, `reason`, ...), `residuals`,
`diversity`, `methods` (every closed-form method that ran, keyed by name), plus
`agreement`, `reprojection_rmse_px`, `warnings`, `verdict` (`{"level": "GOOD" | "CHECK" |
"FAIL", "text": ...}`) and `diagnosis` (the doctor's findings: `code`, `level`, `message`,
`fix`, `frames`), plus `target_scale` (`scale`, `std`: the target's size measured against the
robot, 1 = as given; from the bundle also `measured`, `measured_std` (its data-only estimate),
`prior_std` (the size's tolerance), `used`, `used_std` (the scale the mount was solved with and
the uncertainty of it that is in the mount's error bar)) when measured, `motion_class` (`6-dof`, `one-axis`, `translation-only`:
what the robot's rotations determine, `handeye.solvers.motion`) and `unobservable` (the
parameters the data leave open: `parameter`, `why`, `fix`, `moves_with`, `held_at` in metres
or degrees; empty for 6-DOF data). Refining solvers add their own blocks (`std`,
`covariance`, `noise`, `refinement`, ...); an unobservable mount parameter's `std` entry and
its covariance row and column are null (held by a gauge, not measured).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from handeye._arrays import checked_mapping
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import InvalidInputError, prefixed_errors
from handeye.files import jsonable
from handeye.geometry import (
    Pose,
)
from handeye.units import deg_from_rad, mm_from_m

if TYPE_CHECKING:  # the writer's types; the reader (`handeye export`) stays light without them
    from handeye.calibration import Calibration
    from handeye.findings import Finding
    from handeye.solvers.bundle import BundleResult, CorrelatedNoise, NoiseLevels
    from handeye.validation.verify import Verification

DATASET_FORMAT = "handeye.dataset/1"
"""The data set format's tag (`handeye.data.codec.FORMAT_TAG`), to name a swapped argument."""

RESULT_FORMAT = "handeye.result/1"


@dataclass(frozen=True, slots=True, kw_only=True)
class ResultDocument:
    """The parts of a result document that exports need."""

    setup: Setup
    mount: Pose
    target_pose: Pose | None
    solver: str
    method: str | None
    camera: CameraModel | None
    raw: Mapping[str, Any]

    @property
    def target_scale(self) -> float:
        """The target size (over the nominal) the mount was solved with (`target_scale.used`)."""
        block = self.raw.get("target_scale")
        used = block.get("used") if isinstance(block, Mapping) else None
        if isinstance(used, int | float) and not isinstance(used, bool) and used > 0.0:
            return float(used)
        return 1.0


def pose_to_list(pose: Pose) -> list[list[float]]:
    """Serialise a pose as a nested 4x4 list (metres)."""
    return [[float(v) for v in row] for row in pose.as_matrix()]


def _pose_at(data: Mapping[str, Any], key: str, where: str) -> Pose:
    with prefixed_errors(f"{where}.{key}"):
        return Pose.from_matrix(data[key])


def parse_result(data: Mapping[str, Any], *, where: str = "result") -> ResultDocument:
    """Parse a `handeye.result/1` document.

    Raises:
        InvalidInputError: If the format tag, setup or mount is missing or malformed.
    """
    data = checked_mapping(data, where=where, expected="a JSON object")
    if data.get("format") == DATASET_FORMAT:
        msg = (
            f"{where}: is a data set ({DATASET_FORMAT}), expected a result ({RESULT_FORMAT}); "
            "the arguments may be swapped (the result comes first)"
        )
        raise InvalidInputError(msg, field="result")
    verdict = data.get("verdict")
    level = verdict.get("level") if isinstance(verdict, Mapping) else None
    if data.get("format") == RESULT_FORMAT and level == "FAIL" and data.get("refused"):
        msg = f"{where}: holds no calibration: the solve was refused ({data['refused']})"
        raise InvalidInputError(msg, field="result")
    if data.get("format") != RESULT_FORMAT:
        msg = f"{where}.format: expected '{RESULT_FORMAT}', got {data.get('format')!r}"
        raise InvalidInputError(msg)
    setup = Setup.parse(data.get("setup", ""), where=f"{where}.setup")
    if setup.mount_name not in data:
        msg = f"{where}.{setup.mount_name}: missing (required for a {setup.value} result)"
        raise InvalidInputError(msg)
    mount = _pose_at(data, setup.mount_name, where)
    target = None
    if data.get(setup.target_name) is not None:
        target = _pose_at(data, setup.target_name, where)
    camera = None
    if data.get("camera") is not None:
        camera = CameraModel.from_dict(data["camera"], where=f"{where}.camera")
    return ResultDocument(
        setup=setup,
        mount=mount,
        target_pose=target,
        solver=str(data.get("solver", "")),
        method=None if data.get("method") is None else str(data.get("method")),
        camera=camera,
        raw=data,
    )


def load_result(path: str | Path) -> ResultDocument:
    """Read a result JSON file.

    Raises:
        InvalidInputError: If the file is missing, not JSON, or not a result document.
    """
    p = Path(path)
    if p.is_dir():
        msg = (
            f"result file '{p}': is a folder, expected a result JSON file (written by "
            "`handeye solve DATASET --out result.json`); if it is the data set, the arguments "
            "may be swapped (the result comes first)"
        )
        raise InvalidInputError(msg, field="result")
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        msg = f"result file '{p}': not found"
        raise InvalidInputError(msg, field="result") from None
    except (OSError, UnicodeDecodeError) as err:
        msg = f"result file '{p}': cannot be read as text ({err})"
        raise InvalidInputError(msg, field="result") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        msg = f"result file '{p}': invalid JSON at line {err.lineno} column {err.colno}: {err.msg}"
        raise InvalidInputError(msg) from None
    return parse_result(data, where=f"result file '{p}'")


def write_result(
    folder: Path, cal: Any, *, path: Path | None = None, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Write the result document (default `folder/result.json`) and return it.

    `extra` adds keys (e.g. a capture session's `goal`).
    """
    from handeye.files import atomic_write_text, jsonable
    from handeye.io.results import calibration_document

    doc: dict[str, Any] = calibration_document(cal, dataset=str(folder.resolve()))
    doc.update(extra or {})
    target = path if path is not None else folder / "result.json"
    atomic_write_text(target, json.dumps(jsonable(doc), indent=2) + "\n")
    return doc


def _frames(cal: Calibration) -> list[dict[str, Any]]:
    position = {index: k for k, index in enumerate(cal.prepared.indices)}
    out = []
    for status in cal.frames:
        entry: dict[str, Any] = {
            "index": status.index,
            "used": status.used,
            "reason": status.reason,
            "kind": status.kind,
            "n_corners": status.n_corners,
        }
        k = position.get(status.index)
        if k is not None:
            entry["pnp_rms_px"] = cal.prepared.pnp_rms_px[k]
            entry["reprojection_rmse_px"] = cal.per_frame_rmse_px[k]
        out.append(entry)
    return out


def _residuals(cal: Calibration) -> dict[str, Any]:
    """The reference module's residuals block; each per-pose entry also names its data set frame."""
    from handeye.io.quality_json import residuals_to_dict

    block = residuals_to_dict(cal.residuals)
    used = {s.index: s.used for s in cal.frames}
    for k, entry in enumerate(block.get("per_pose", [])):
        index = cal.prepared.indices[k]
        entry["frame_index"] = index
        entry["used_in_fit"] = used.get(index, True)
    return block


def _methods(cal: Calibration) -> dict[str, Any]:
    setup = cal.setup
    deviations = {d.method: d for d in cal.agreement.deviations}
    out: dict[str, Any] = {}
    for outcome in cal.comparison.outcomes:
        entry: dict[str, Any] = {"failed": outcome.failed}
        if outcome.result is not None:
            entry[setup.mount_name] = pose_to_list(outcome.result.mount)
            entry[setup.target_name] = pose_to_list(outcome.result.target_pose)
        if outcome.failed:
            entry["reason"] = outcome.reason
        dev = deviations.get(outcome.method)
        if dev is not None:
            entry["rotation_from_median_deg"] = deg_from_rad(dev.rotation_deviation_rad)
            entry["translation_from_median_mm"] = mm_from_m(dev.translation_deviation_m)
        out[outcome.method.value] = entry
    return out


def calibration_document(cal: Calibration, *, dataset: str | None = None) -> dict[str, Any]:
    """Return the result document of a calibration (plain JSON types, no NaN/inf).

    Args:
        cal: The calibration.
        dataset: Path of the data set it was solved from (stored as `"dataset"`, so that
            reports can find the images), or None.
    """
    from handeye.io.options import options_to_values
    from handeye.io.quality_json import diversity_to_dict

    camera: dict[str, Any] | None = None
    if cal.camera is not None:
        camera = cal.camera.as_dict()
        camera["calibrated_from_data"] = cal.prepared.intrinsics is not None
        if cal.prepared.intrinsics is not None:
            camera["rms_px"] = cal.prepared.intrinsics.rms_px
    doc: dict[str, Any] = {
        "format": RESULT_FORMAT,
        "setup": cal.setup.value,
        "solver": cal.solver.value,
        "method": None if cal.method is None else cal.method.value,
        "start_method": None if cal.start_method is None else cal.start_method.value,
        "result": cal.result_label,
        "options": options_to_values(cal.options),
        cal.setup.mount_name: pose_to_list(cal.mount),
        cal.setup.target_name: pose_to_list(cal.target_pose),
        "camera": camera,
        "frames": _frames(cal),
        "residuals": _residuals(cal),
        "diversity": diversity_to_dict(cal.diversity),
        "methods": _methods(cal),
        "agreement": {
            "max_rotation_spread_deg": deg_from_rad(cal.agreement.max_pairwise_rotation_rad),
            "max_translation_spread_mm": mm_from_m(cal.agreement.max_pairwise_translation_m),
            "failed": [o.method.value for o in cal.agreement.failed],
            "n_methods": len(cal.agreement.deviations),
        },
        "rotation_variety": {
            "axis_span_ratio": cal.variety.axis_span_ratio,
            "mean_angle_deg": deg_from_rad(cal.variety.mean_angle_rad),
        },
        "reprojection_rmse_px": cal.reprojection_rmse_px,
        "warnings": list(cal.warnings),
        "verdict": {"level": cal.level.value, "text": cal.verdict},
        "diagnosis": diagnosis_to_list(cal.diagnosis),
    }
    if cal.time_offset is not None:
        doc["time_offset"] = {
            "seconds": cal.time_offset.seconds,
            "std_seconds": cal.time_offset.std_seconds,
        }
    scale_block = _target_scale_block(cal)
    if scale_block is not None:
        doc["target_scale"] = scale_block
    doc.update(_motion_blocks(cal))
    if dataset is not None:
        doc["dataset"] = dataset
    doc.update(_refinement_blocks(cal, doc["frames"]))
    cleaned: dict[str, Any] = jsonable(doc)
    return cleaned


def _target_scale_block(cal: Calibration) -> dict[str, Any] | None:
    """`target_scale`: the doctor's closed-form measure, and the bundle's evidence."""
    bundle = cal.bundle.target_scale if cal.bundle is not None else None
    if cal.target_scale is None and bundle is None:
        return None
    block: dict[str, Any] = {"scale": cal.target_scale, "std": cal.target_scale_std}
    if bundle is not None:
        evidence = bundle.as_dict()
        if cal.target_scale is None:
            block = {"scale": evidence["measured"], "std": evidence["measured_std"]}
        block.update(evidence)
    return block


def agreement_words(block: Mapping[str, Any]) -> str:
    """The `agreement` block in words: the spread, or why there is none to measure."""
    failed = [str(m) for m in block.get("failed") or []]
    n = block.get("n_methods")
    if isinstance(n, int) and n < 2:
        gone = f" ({len(failed)} failed: {', '.join(failed)})" if failed else ""
        return f"only {n} method produced a result{gone}: no agreement to measure"
    rot, trans = block.get("max_rotation_spread_deg"), block.get("max_translation_spread_mm")
    if not isinstance(rot, int | float) or not isinstance(trans, int | float):
        return "no agreement measured"
    text = f"methods within {rot:.3f} deg and {trans:.2f} mm"
    return text + (f" ({len(failed)} failed: {', '.join(failed)})" if failed else "")


def fitted_residuals(raw: Mapping[str, Any]) -> tuple[list[float], list[float]]:
    """The result's in-sample target residual per fitted frame: (metres, radians).

    From `residuals.per_pose` (`translation_residual_mm`, `rotation_residual_deg`, the frames
    `used_in_fit`); empty lists when the document has none.
    """
    block = raw.get("residuals")
    rows = block.get("per_pose") if isinstance(block, Mapping) else None
    trans: list[float] = []
    rot: list[float] = []
    for row in rows if isinstance(rows, list) else []:
        if not isinstance(row, Mapping) or row.get("used_in_fit") is False:
            continue
        t, r = row.get("translation_residual_mm"), row.get("rotation_residual_deg")
        if isinstance(t, int | float) and isinstance(r, int | float):
            trans.append(float(t) / 1000.0)
            rot.append(float(np.radians(r)))
    return trans, rot


def refused_document(
    findings: Sequence[Finding], *, message: str, dataset: str | None = None
) -> dict[str, Any]:
    """The result document of a solve the doctor refused before a fit: no mount, a FAIL verdict.

    Keys: `format`, `dataset` (when known), `refused` (why, one line), `verdict` (FAIL) and
    `diagnosis` (the findings), so a program calling `handeye ... --json` reads the same keys
    as for a result. `load_result` refuses it, naming the reason.
    """
    text = " ".join(message.split())
    doc: dict[str, Any] = {"format": RESULT_FORMAT}
    if dataset is not None:
        doc["dataset"] = dataset
    doc.update(
        refused=text,
        verdict={"level": "FAIL", "text": f"FAIL: no result: {text}"},
        diagnosis=diagnosis_to_list(findings),
    )
    return doc


def diagnosis_to_list(findings: Sequence[Finding]) -> list[dict[str, Any]]:
    """The doctor's findings as the result document's `diagnosis` list."""
    return [
        {
            "code": f.code.value,
            "level": f.level.value,
            "message": f.message,
            "fix": f.fix,
            "frames": list(f.frames),
        }
        for f in findings
    ]


def verdict_of(doc: Mapping[str, Any]) -> tuple[str, str]:
    """(level, text) of a result document's verdict (older documents hold only the text)."""
    verdict = doc.get("verdict")
    if isinstance(verdict, Mapping):
        return str(verdict.get("level", "CHECK")), str(verdict.get("text", ""))
    text = str(verdict or "")
    level = text.split(":", 1)[0] if text.split(":", 1)[0] in ("GOOD", "CHECK", "FAIL") else "CHECK"
    return level, text


VERIFICATION_FORMAT = "handeye.verification/1"
"""Schema tag of the verification document (`handeye verify --json`)."""


def verification_document(verification: Verification) -> dict[str, Any]:
    """The `handeye.verification/1` JSON document (millimetres and degrees)."""
    return {
        "format": VERIFICATION_FORMAT,
        "heldout": verification.heldout,
        "folds": verification.folds,
        "rmse_px": verification.rmse_px,
        "pnp_floor_px": verification.pnp_floor_px,
        "corner_rms_mm": mm_from_m(verification.corner_rms_m),
        "failed_folds": list(verification.failed_folds),
        "frames": [
            {
                "index": f.index,
                "rmse_px": f.rmse_px,
                "pnp_rmse_px": f.pnp_rmse_px,
                "error_mm": [mm_from_m(v) for v in f.error_m],
                "corner_error_mm": mm_from_m(f.corner_error_m),
                "rotation_error_deg": deg_from_rad(f.rotation_error_rad),
                "distance_mm": mm_from_m(f.distance_m),
            }
            for f in verification.frames
        ],
        "symptoms": [
            {
                "name": s.name,
                "symptom": s.symptom,
                "measured": s.measured,
                "seen": s.seen,
                "cause": s.cause,
                "action": s.action,
            }
            for s in verification.symptoms
        ],
    }


def _motion_blocks(cal: Calibration) -> dict[str, Any]:
    """`motion_class` and `unobservable` (parameters the data leave open, each held by a gauge)."""
    from handeye.data.priors import is_rotation
    from handeye.solvers.motion import classify_motion

    motion = cal.motion
    if motion is None:
        motion = classify_motion(cal.setup, cal.prepared.base_T_flange)
    unobservable = cal.unobservable
    return {
        "motion_class": motion.motion_class.value,
        "unobservable": [
            {
                "parameter": u.parameter,
                "why": u.why,
                "fix": u.fix,
                "moves_with": list(u.moves_with),
                "held_at": deg_from_rad(u.value) if is_rotation(u.parameter) else u.value,
            }
            for u in unobservable
        ],
    }


def _unmeasured(cal: Calibration) -> list[int]:
    """Mount covariance indices (w, v) held by a gauge: their std is null, not measured."""
    from handeye.data.priors import parameter_names

    names = parameter_names(cal.setup)
    return [names.index(u.parameter) for u in cal.unobservable if names.index(u.parameter) < 6]


def _std_block(covariance: Any) -> dict[str, Any]:
    diag = np.sqrt(np.maximum(np.diag(np.asarray(covariance)), 0.0))
    return {
        "rotation_deg": [deg_from_rad(float(v)) for v in diag[:3]],
        "translation_mm": [mm_from_m(float(v)) for v in diag[3:]],
    }


def _error_field_block(field: CorrelatedNoise | None, noise: NoiseLevels) -> dict[str, Any] | None:
    """The robot error shared by nearby poses (`BundleResult.robot_error_field`), or None.

    The independent part is null on an axis the fit held exact.
    """
    if field is None:
        return None
    rot = noise.robot_rot_noise_rad > 0.0
    trans = noise.robot_trans_noise_m > 0.0
    return {
        "flange_mm": mm_from_m(field.flange_m) if trans else None,
        "flange_deg": deg_from_rad(field.flange_rad) if rot else None,
        "base_mm": mm_from_m(field.base_m),
        "base_deg": deg_from_rad(field.base_rad),
        "turning_mm": mm_from_m(field.turning_m),
        "turning_deg": deg_from_rad(field.turning_rad),
        "independent_mm": mm_from_m(field.independent_m) if trans else None,
        "independent_deg": deg_from_rad(field.independent_rad) if rot else None,
        "length_mm": mm_from_m(field.length_m),
        "length_deg": deg_from_rad(field.length_rad),
        "log_likelihood_gain": 0.5 * field.reml_gain,
        "frames_fitted": field.frames_fitted,
    }


def _robot_calibration_block(ref: BundleResult) -> dict[str, Any]:
    """`robot_calibration`: the kinematic corrections and the held-out scores behind them."""
    calibration = ref.robot_calibration
    if calibration is None:  # pragma: no cover - the caller checks
        return {}
    out = calibration.as_dict()
    selection = ref.kinematics
    out["candidates"] = (
        []
        if selection is None
        else [
            {
                "kinematics": c.kind.value,
                "parameters": len(c.parameters),
                "heldout_rmse_px": c.heldout_rmse_px,
                "gain": c.gain,
            }
            for c in selection.candidates
        ]
    )
    return out


def _refinement_blocks(cal: Calibration, frames: list[dict[str, Any]]) -> dict[str, Any]:
    """`std`, `covariance`, `refinement`, `noise`, `robot_model` and per-frame evidence."""
    from handeye.solvers.bundle import BundleResult
    from handeye.solvers.refine import RefinementResult

    ref = cal.refinement
    if isinstance(ref, RefinementResult):  # no error bar: it trusts the robot poses
        return {"refinement": ref.refinement_dict()}
    if ref is None or cal.covariance is None:
        return {}
    covariance = np.array(cal.covariance, dtype=np.float64)
    for k in _unmeasured(cal):
        covariance[k, :] = covariance[:, k] = np.nan
    out: dict[str, Any] = {
        "std": _std_block(covariance),
        "covariance": covariance.tolist(),
        "covariance_order": ["rx_rad", "ry_rad", "rz_rad", "tx_m", "ty_m", "tz_m"],
    }
    if not isinstance(ref, BundleResult):
        return out
    per_frame = ref.per_frame_rmse_px
    out["refinement"] = {
        "rmse_pixels": ref.rmse_px,
        "per_pose_rmse_pixels": list(per_frame),
        "iterations": ref.iterations,
        "success": ref.success,
        "message": ref.message,
    }
    noise = ref.noise
    out["noise"] = {
        "pixel_px": noise.pixel_noise_px,
        "robot_translation_mm": mm_from_m(noise.robot_trans_noise_m),
        "robot_rotation_deg": deg_from_rad(noise.robot_rot_noise_rad),
        "estimated": list(ref.noise_estimated),
    }
    selection = ref.model_selection
    out["robot_model"] = {
        "chosen": ref.robot_model.value,
        "reason": None if selection is None else selection.reason,
        "candidates": []
        if selection is None
        else [
            {
                "model": c.model.value,
                "robot_translation_mm": mm_from_m(c.robot_trans_noise_m),
                "robot_rotation_deg": deg_from_rad(c.robot_rot_noise_rad),
                "heldout_rmse_px": c.heldout_rmse_px,
            }
            for c in selection.candidates
        ],
    }
    if ref.robot_calibration is not None:
        out["robot_calibration"] = _robot_calibration_block(ref)
    out["intrinsics_refined"] = ref.intrinsics_refined
    out["intrinsics_share"] = {
        "rotation": ref.camera_share[0],
        "translation": ref.camera_share[1],
    }
    out["covariance_inflation"] = {
        "rotation": ref.covariance_inflation[0],
        "translation": ref.covariance_inflation[1],
    }
    out["robot_error_field"] = _error_field_block(ref.robot_error_field, ref.noise)
    by_index = {f["index"]: f for f in frames}
    for status in ref.frames:
        entry = by_index.get(cal.prepared.indices[status.index])
        if entry is None:
            continue
        entry["bundle"] = {
            "used": status.used,
            "reason": status.reason.value,
            "message": status.message,
            "robot_correction_mm": mm_from_m(status.correction_trans_m),
            "robot_correction_deg": deg_from_rad(status.correction_rot_rad),
            "mahalanobis_sq": status.mahalanobis_sq,
            "log_p_value": status.log_p_value,
            "rmse_px": status.rmse_px,
            "chain_rmse_px": status.chain_rmse_px,
            "pnp_rmse_px": status.pnp_rmse_px,
        }
    return out


__all__ = [
    "RESULT_FORMAT",
    "VERIFICATION_FORMAT",
    "ResultDocument",
    "agreement_words",
    "calibration_document",
    "diagnosis_to_list",
    "fitted_residuals",
    "load_result",
    "parse_result",
    "pose_to_list",
    "refused_document",
    "verdict_of",
    "verification_document",
]
