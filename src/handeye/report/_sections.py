"""Sections of the HTML report: each builds one part of the page from the result document.

Every string from the document goes through `html.escape`; JSON embedded in `<script>` goes
through `script_json`. Values shown in millimetres and degrees come straight from the
document's `*_mm` / `*_deg` keys, or from its 4x4 matrices (metres, radians) through `units`.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose, rpy_from_matrix
from handeye.io.results import agreement_words, verdict_of
from handeye.report._figures import residual_chart
from handeye.units import deg_from_rad, mm_from_m

_KNOWN_KEYS = frozenset(
    {
        "format",
        "setup",
        "solver",
        "method",
        "flange_T_camera",
        "base_T_camera",
        "base_T_target",
        "flange_T_target",
        "camera",
        "frames",
        "residuals",
        "diversity",
        "methods",
        "agreement",
        "rotation_variety",
        "reprojection_rmse_px",
        "warnings",
        "verdict",
        "dataset",
        "std",
        "covariance",
    }
)

_DIVERSITY_ROWS = (
    ("n_poses", "poses", "", 0),
    ("n_pairs", "pose pairs", "", 0),
    ("mean_rotation_angle_deg", "mean rotation between poses", "°", 2),
    ("min_rotation_angle_deg", "min rotation between poses", "°", 2),
    ("max_rotation_angle_deg", "max rotation between poses", "°", 2),
    ("mean_pair_translation_mm", "mean translation between poses", " mm", 1),
    ("max_pair_translation_mm", "max translation between poses", " mm", 1),
    ("translation_condition_number", "translation condition number", "", 3),
    ("mean_axis_pair_angle_deg", "mean angle between rotation axes", "°", 2),
    ("min_axis_pair_angle_deg", "min angle between rotation axes", "°", 2),
    ("max_axis_pair_angle_deg", "max angle between rotation axes", "°", 2),
    ("mean_axis_density", "mean axis density", "", 2),
    ("max_axis_density", "max axis density", "", 2),
    ("axis_density_ratio", "axis density ratio", "", 3),
)


def _block(doc: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = doc.get(key)
    return value if isinstance(value, Mapping) else {}


def escape(value: object) -> str:
    """Return `str(value)` escaped for HTML text and attribute values."""
    return html.escape(str(value), quote=True)


_e = escape


def _f(value: Any, digits: int = 2, suffix: str = "") -> str:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return "–"
    return f"{value:.{digits}f}{suffix}"


def script_json(value: Any) -> str:
    """Serialise `value` as JSON that is safe inside a `<script>` element."""
    text = json.dumps(value, separators=(",", ":"), allow_nan=False)
    for char, code in (("<", "\\u003c"), (">", "\\u003e"), ("&", "\\u0026")):
        text = text.replace(char, code)
    return text.replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


# ---- pose formatting ---------------------------------------------------------------------------


def _axis_angle(pose: Pose) -> tuple[float, np.ndarray[Any, Any]]:
    rotvec = pose.rotvec
    angle = float(np.linalg.norm(rotvec))
    axis = rotvec / angle if angle > 0 else np.array([0.0, 0.0, 1.0])
    return angle, axis


def _open_parameters(doc: Mapping[str, Any], name: str) -> tuple[str, ...]:
    """The quantities of `name` (`translation_z`, ...) the result says the data left open."""
    entries = doc.get("unobservable")
    if not isinstance(entries, list):
        return ()
    names = [str(u.get("parameter", "")) for u in entries if isinstance(u, Mapping)]
    return tuple(p.removeprefix(f"{name}.") for p in names if p.startswith(f"{name}."))


def _translation_cell(shown: float, spread: float | None, *, open_: bool, cell_id: str) -> str:
    """One translation cell (millimetres); an axis the data left open shows no measurement."""
    if open_:
        return (
            f'<td class="num big undetermined" id="{cell_id}">not determined'
            f' <span class="std">(held at {shown:.2f}, not measured)</span></td>'
        )
    std = f' <span class="std">± {spread:.2f}</span>' if spread is not None else ""
    return f'<td class="num big" id="{cell_id}">{shown:.2f}{std}</td>'


def _pose_rows(
    pose: Pose, std: Mapping[str, Any] | None, *, prefix: str, open_: tuple[str, ...] = ()
) -> str:
    """Table rows: translation (mm, ± std), rotation as rpy and axis-angle (°), quaternion.

    `open_`: the pose's parameters the data left open (`translation_z`, `rotation_x`, ...).
    """
    trans = [mm_from_m(float(v)) for v in pose.translation]
    trans_std = [_finite(v) for v in std.get("translation_mm") or ()] if std else []
    trans_std = trans_std if len(trans_std) == 3 else [None, None, None]
    rot_std = _triple(std.get("rotation_deg")) if std else None
    cells = [
        _translation_cell(
            trans[k],
            trans_std[k],
            open_=f"translation_{name}" in open_,
            cell_id=f"{prefix}-t{name}",
        )
        for k, name in enumerate("xyz")
    ]
    rpy = [deg_from_rad(float(v)) for v in rpy_from_matrix(pose.rotation)]
    angle, axis = _axis_angle(pose)
    quat = pose.quat_wxyz
    rows = [
        '<tr><th></th><th class="num">x</th><th class="num">y</th><th class="num">z</th></tr>',
        f"<tr><th>translation (mm)</th>{''.join(cells)}</tr>",
        "<tr><th>roll / pitch / yaw (°, fixed XYZ)</th>"
        + "".join(f'<td class="num" id="{prefix}-rpy{k}">{v:.3f}</td>' for k, v in enumerate(rpy))
        + "</tr>",
        f'<tr><th>axis (angle <span id="{prefix}-angle">{deg_from_rad(angle):.3f}</span>°)</th>'
        + "".join(f'<td class="num">{v:+.4f}</td>' for v in axis)
        + "</tr>",
    ]
    if rot_std is not None:
        rows.append(
            "<tr><th>rotation std (°, about x / y / z)</th>"
            + "".join(f'<td class="num std">± {v:.3f}</td>' for v in rot_std)
            + "</tr>"
        )
    rotations = [q.removeprefix("rotation_") for q in open_ if q.startswith("rotation_")]
    if rotations:
        rows.append(
            '<tr class="undetermined"><th>not determined by the data</th>'
            f'<td colspan="3">rotation about {", ".join(rotations)} (held, not measured)</td></tr>'
        )
    rows.append(
        "<tr><th>quaternion w x y z</th>"
        f'<td class="num quat" colspan="3">{" ".join(f"{v:+.6f}" for v in quat)}</td></tr>'
    )
    return '<table class="pose">' + "".join(rows) + "</table>" + _matrix_details(pose)


def _triple(value: Any) -> list[float] | None:
    if not isinstance(value, Sequence) or len(value) != 3:
        return None
    out = [_finite(v) for v in value]
    return None if any(v is None for v in out) else [float(v) for v in out if v is not None]


def _finite(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _matrix_details(pose: Pose) -> str:
    rows = "".join(
        "<tr>" + "".join(f'<td class="num">{v:.6f}</td>' for v in row) + "</tr>"
        for row in pose.as_matrix()
    )
    return f'<details><summary>4×4 matrix (metres)</summary><table class="grid-table">{rows}</table></details>'


# ---- sections ----------------------------------------------------------------------------------


def _diagnosis(doc: Mapping[str, Any]) -> str:
    findings = [f for f in doc.get("diagnosis") or [] if isinstance(f, Mapping)]
    if not findings:
        return ""
    items = "".join(
        f'<li class="{_e(str(f.get("level", "CHECK")).lower())}"><b>{_e(f.get("level"))} '
        f"<code>{_e(f.get('code'))}</code></b>: {_e(f.get('message'))}. "
        f"<i>Fix:</i> {_e(f.get('fix'))}</li>"
        for f in findings
    )
    return f'<ul class="diagnosis" id="diagnosis">{items}</ul>'


def header(doc: Mapping[str, Any], setup: Setup) -> str:
    """Title, setup/result/start line, the verdict banner and the doctor's findings."""
    level, verdict = verdict_of(doc)
    verdict = verdict or "no verdict in the result"
    kind = {"GOOD": "good", "FAIL": "fail"}.get(level, "check")
    facts = [
        f"<b>{_e(setup.value)}</b>",
        f"result <b>{_e(doc.get('result') or doc.get('solver', '–'))}</b>",
    ]
    if doc.get("start_method"):
        facts.append(f"start <b>{_e(doc['start_method'])}</b>")
    if doc.get("dataset"):
        facts.append(f"data set <code>{_e(doc['dataset'])}</code>")
    return (
        "<header><h1>Hand-eye calibration report</h1>"
        f'<p class="sub">{" · ".join(facts)}</p>'
        f'<div class="verdict {kind}" id="verdict">{_e(verdict)}</div>'
        f"{_diagnosis(doc)}</header>"
    )


def summary(doc: Mapping[str, Any], setup: Setup, mount: Pose, target: Pose | None) -> str:
    """Cards: the mount (± std when present), the target pose and the quality numbers."""
    std = _block(doc, "std") or None
    cards = [
        f'<div class="card mount" id="mount"><h3>{_e(setup.mount_name)} '
        f'<span class="muted">({"camera on the flange" if setup is Setup.EYE_IN_HAND else "camera in the base frame"})</span></h3>'
        + _pose_rows(mount, std, prefix="mount", open_=_open_parameters(doc, setup.mount_name))
        + "</div>"
    ]
    if target is not None:
        cards.append(
            f'<div class="card" id="target-pose"><h3>{_e(setup.target_name)}</h3>'
            + _pose_rows(
                target, None, prefix="target", open_=_open_parameters(doc, setup.target_name)
            )
            + "</div>"
        )
    frames = doc.get("frames") or []
    used = sum(1 for f in frames if isinstance(f, Mapping) and f.get("used"))
    residuals = _block(_block(doc, "residuals"), "summary")
    agreement = _block(doc, "agreement")
    rows = [
        ("frames used", f"{used} / {len(frames)}"),
        ("reprojection through the chain", _f(doc.get("reprojection_rmse_px"), 3, " px RMS")),
        (
            "target scatter (translation mean / max)",
            f"{_f(residuals.get('translation_mean_mm'), 2)} / {_f(residuals.get('translation_max_mm'), 2)} mm",
        ),
        (
            "target scatter (rotation mean / max)",
            f"{_f(residuals.get('rotation_mean_deg'), 3)} / {_f(residuals.get('rotation_max_deg'), 3)}°",
        ),
        ("closed-form methods", agreement_words(agreement)),
    ]
    seconds, std_s = (
        _block(doc, "time_offset").get("seconds"),
        _block(doc, "time_offset").get("std_seconds"),
    )
    if isinstance(seconds, int | float):  # a robot stream aligned to the camera's clock
        spread = _f(1000.0 * std_s, 2) if isinstance(std_s, int | float) else "–"
        rows.append(
            (
                "time offset (camera clock minus robot clock)",
                f"{_f(1000.0 * seconds, 2)} ± {spread} ms",
            )
        )
    camera = doc.get("camera")
    if isinstance(camera, Mapping) and camera.get("K") is not None:
        k = camera["K"]
        source = "calibrated from the data set" if camera.get("calibrated_from_data") else "given"
        rms = f", RMS {_f(camera.get('rms_px'), 3)} px" if camera.get("rms_px") is not None else ""
        rows.append(
            (
                f"camera ({source}{rms})",
                f"{_e(camera.get('width'))}×{_e(camera.get('height'))}, fx {_f(k[0][0])}, "
                f"fy {_f(k[1][1])}, cx {_f(k[0][2])}, cy {_f(k[1][2])}",
            )
        )
    table = "".join(f"<tr><th>{_e(a)}</th><td>{b}</td></tr>" for a, b in rows)
    cards.append(
        f'<div class="card" id="quality"><h3>Quality</h3><table class="kv">{table}</table></div>'
    )
    return '<section class="cards">' + "".join(cards) + "</section>"


def warnings_section(doc: Mapping[str, Any]) -> str:
    """The result's warnings as a list (empty string when there are none)."""
    items = [w for w in doc.get("warnings") or [] if w]
    if not items:
        return ""
    lis = "".join(f"<li>{_e(w)}</li>" for w in items)
    return f'<section id="warnings"><h2>Warnings</h2><ul class="warnings">{lis}</ul></section>'


def residual_section(doc: Mapping[str, Any]) -> str:
    """Per-frame RMSE chart plus the reasons of unused frames."""
    frames = [f for f in doc.get("frames") or [] if isinstance(f, Mapping)]
    if not frames:
        return '<section id="residuals"><h2>Per-frame residuals</h2><p class="muted">The result lists no frames.</p></section>'
    unused = [f for f in frames if not f.get("used")]
    notes = [f for f in frames if f.get("used") and f.get("reason")]
    caption = ""
    if unused:
        caption += (
            '<p><b>Not used:</b></p><ul class="warnings">'
            + "".join(
                f"<li>frame {_e(f.get('index'))}: {_e(f.get('reason') or 'no reason given')}</li>"
                for f in unused
            )
            + "</ul>"
        )
    if notes:
        caption += (
            '<p><b>Notes:</b></p><ul class="warnings">'
            + "".join(f"<li>frame {_e(f.get('index'))}: {_e(f.get('reason'))}</li>" for f in notes)
            + "</ul>"
        )
    legend = (
        '<p class="legend"><span><i class="swatch" style="background:#3182bd"></i>RMSE of the corners '
        "predicted through the robot chain</span>"
        '<span><i class="swatch" style="background:#e6550d"></i>above '
        '2× the median</span><span><i class="swatch" style="background:#1d2430;height:2px"></i>'
        "the frame's own PnP fit</span>"
        '<span><i class="swatch" style="background:#fbe3e3"></i>not used (hover for the reason)</span></p>'
    )
    return (
        '<section id="residuals"><h2>Per-frame residuals</h2>'
        f'<figure class="chart">{residual_chart(frames)}</figure>{legend}{caption}</section>'
    )


def images_section(figures: Sequence[str], note: str | None) -> str:
    """The worst and best frames with their corner overlays (or why there are none)."""
    head = '<section id="images"><h2>Worst and best frames</h2>'
    if not figures:
        return head + f'<p class="muted">{_e(note or "No images to show.")}</p></section>'
    controls = (
        '<p class="legend"><span><i class="swatch" style="background:#22c55e"></i>detected corners</span>'
        '<span><i class="swatch" style="background:#ff2d78"></i>predicted by the calibration</span>'
        '<span><i class="swatch" style="background:#ffd400"></i>error vector, magnified '
        '<select id="err-gain"><option value="1">×1</option><option value="5" selected>×5</option>'
        '<option value="20">×20</option></select></span></p>'
    )
    extra = f'<p class="muted">{_e(note)}</p>' if note else ""
    return (
        head
        + controls
        + '<div class="images">'
        + "".join(figures)
        + "</div>"
        + extra
        + "</section>"
    )


def scene_section(scene: Mapping[str, Any], note: str | None) -> str:
    """The 3D view: canvas, controls, legend and its JSON data."""
    extra = f'<p class="muted">{_e(note)}</p>' if note else ""
    return (
        '<section id="scene"><h2>3D view</h2>'
        '<div class="viewer"><canvas id="scene3d" aria-label="3D view of the calibration"></canvas>'
        '<button type="button" id="scene-reset">reset view</button>'
        '<span class="hint">drag: rotate · shift-drag: pan · wheel: zoom</span></div>'
        '<p class="legend"><span><i class="swatch" style="background:#d62728"></i>x</span>'
        '<span><i class="swatch" style="background:#2ca02c"></i>y</span>'
        '<span><i class="swatch" style="background:#1f77b4"></i>z</span>'
        '<span><i class="swatch" style="background:#7b3fb5"></i>camera</span>'
        '<span><i class="swatch" style="background:#e07b00"></i>target</span>'
        '<span><i class="swatch" style="background:#9aa3ad"></i>flange path (faded axes: unused frames)</span></p>'
        f"{extra}"
        f'<script type="application/json" id="scene-data">{script_json(scene)}</script></section>'
    )


def diversity_section(doc: Mapping[str, Any]) -> str:
    """Pose-diversity feedback, warnings and the contract numbers."""
    div = _block(doc, "diversity")
    rows = []
    for key, label, unit, digits in _DIVERSITY_ROWS:
        if key not in div:
            continue
        value = div[key]
        if value is None:
            text = "∞ (singular)" if key == "translation_condition_number" else "–"
        else:
            text = _f(value, digits, unit)
        rows.append(f'<tr><th>{_e(label)}</th><td class="num">{_e(text)}</td></tr>')
    axis = div.get("clustered_axis_direction")
    if isinstance(axis, Sequence) and len(axis) == 3:
        rows.append(
            '<tr><th>clustered rotation axis</th><td class="num">'
            + _e(", ".join(_f(v, 3) for v in axis))
            + "</td></tr>"
        )
    variety = _block(doc, "rotation_variety")
    if variety:
        rows.append(
            f'<tr><th>rotation axis span ratio</th><td class="num">{_e(_f(variety.get("axis_span_ratio"), 3))}</td></tr>'
        )
    feedback = div.get("feedback")
    warnings = [w for w in div.get("warnings") or [] if w]
    parts = ['<section id="diversity"><h2>Pose diversity</h2>']
    if feedback:
        parts.append(f'<div class="feedback" id="feedback">{_e(feedback)}</div>')
    if warnings:
        parts.append(
            '<ul class="warnings">' + "".join(f"<li>{_e(w)}</li>" for w in warnings) + "</ul>"
        )
    parts.append(f'<table class="kv" style="max-width:560px">{"".join(rows)}</table></section>')
    return "".join(parts)


def _method_row(name: str, status: str, klass: str, entry: Mapping[str, Any], key: str) -> str:
    """One row of the method table: the mount `entry[key]`, and its deviation from the median."""
    pose = None
    if entry.get(key) is not None:
        try:
            pose = Pose.from_matrix(entry[key])
        except InvalidInputError:
            pose = None
    if pose is not None:
        trans = "".join(f'<td class="num">{mm_from_m(float(v)):.2f}</td>' for v in pose.translation)
        angle, axis = _axis_angle(pose)
        rot = f'<td class="num">{deg_from_rad(angle):.3f}</td><td>({", ".join(f"{v:+.3f}" for v in axis)})</td>'
    else:
        trans = '<td class="num">–</td>' * 3
        rot = '<td class="num">–</td><td></td>'
    return (
        f'<tr class="{klass}" data-method="{_e(name)}"><td>{_e(name)}</td><td>{status}</td>{trans}{rot}'
        f'<td class="num">{_f(entry.get("rotation_from_median_deg"), 3)}</td>'
        f'<td class="num">{_f(entry.get("translation_from_median_mm"), 2)}</td></tr>'
    )


def methods_section(doc: Mapping[str, Any], setup: Setup) -> str:
    """Every closed-form method's mount and deviation from the median, and the result's row.

    With a refining solver the closed form it started from is marked as the start, and the
    result (the solver's mount) has its own row.
    """
    methods = _block(doc, "methods")
    chosen = doc.get("method")
    head = (
        '<thead><tr><th>method</th><th>status</th><th class="num">x (mm)</th><th class="num">y (mm)</th>'
        '<th class="num">z (mm)</th><th class="num">rotation (°)</th><th>axis</th>'
        '<th class="num">Δ rotation from median (°)</th><th class="num">Δ translation from median (mm)</th></tr></thead>'
    )
    start = doc.get("start_method")  # set when a refining solver made the result from it
    rows = []
    for name, entry in methods.items():
        if not isinstance(entry, Mapping):
            continue
        failed = bool(entry.get("failed"))
        if failed:
            status = f"failed: {_e(entry.get('reason') or 'no reason given')}"
        elif start is not None and name == start:
            status = f"start of the {_e(doc.get('solver', 'refinement'))}"
        else:
            status = "<b>result</b>" if start is None and name == chosen else "ok"
        klass = "failed" if failed else ("chosen" if "result" in status else "")
        rows.append(_method_row(name, status, klass, entry, setup.mount_name))
    if start is not None and doc.get(setup.mount_name) is not None:
        label = str(doc.get("result") or doc.get("solver") or "result")
        rows.append(_method_row(label, "<b>result</b>", "chosen", doc, setup.mount_name))
    if not rows:
        return '<section id="methods"><h2>Method comparison</h2><p class="muted">The result lists no methods.</p></section>'
    return (
        f'<section id="methods"><h2>Method comparison ({_e(setup.mount_name)})</h2>'
        f'<table class="grid-table">{head}<tbody>{"".join(rows)}</tbody></table></section>'
    )


def verification_section(doc: Mapping[str, Any]) -> str:
    """Held-out (or new-pose) prediction of the target, and the symptom table."""
    ver = _block(doc, "verification")
    frames = [f for f in ver.get("frames") or [] if isinstance(f, Mapping)]
    if not frames:
        return ""
    how = (
        f"held out: {_e(ver.get('folds'))} folds, each frame predicted from a fit of the others"
        if ver.get("heldout")
        else "frames the calibration did not fit, predicted with it"
    )
    rows = "".join(
        f'<tr><td>{_e(f.get("index"))}</td><td class="num">{_e(_f(f.get("rmse_px"), 3))}</td>'
        f'<td class="num">{_e(_f(f.get("pnp_rmse_px"), 3))}</td>'
        f'<td class="num">{_e(_f(f.get("corner_error_mm"), 2))}</td>'
        f'<td class="num">{_e(_f(f.get("rotation_error_deg"), 3))}</td></tr>'
        for f in frames
    )
    symptoms = "".join(
        f'<tr class="{"seen" if s.get("seen") else ""}"><td>{"✔" if s.get("seen") else ""}</td>'
        f"<td>{_e(s.get('symptom'))}</td><td>{_e(s.get('measured'))}</td>"
        f"<td>{_e(s.get('cause') if s.get('seen') else '')}</td>"
        f"<td>{_e(s.get('action') if s.get('seen') else '')}</td></tr>"
        for s in ver.get("symptoms") or []
        if isinstance(s, Mapping)
    )
    return (
        '<section id="verification"><h2>Prediction of frames it did not fit</h2>'
        f'<p class="sub">{how}: corners {_e(_f(ver.get("rmse_px"), 3))} px RMS (PnP floor '
        f"{_e(_f(ver.get('pnp_floor_px'), 3))} px), target corners "
        f"{_e(_f(ver.get('corner_rms_mm'), 2))} mm RMS</p>"
        '<table class="grid-table"><thead><tr><th>symptom seen</th><th>symptom</th>'
        "<th>measured</th><th>likely cause</th><th>what to do</th></tr></thead>"
        f"<tbody>{symptoms}</tbody></table>"
        "<details><summary>per frame</summary><table><thead><tr><th>frame</th>"
        '<th class="num">corners (px)</th><th class="num">PnP floor (px)</th>'
        '<th class="num">target (mm)</th><th class="num">rotation (°)</th></tr></thead>'
        f"<tbody>{rows}</tbody></table></details></section>"
    )


def extra_section(doc: Mapping[str, Any]) -> str:
    """Covariance and solver blocks the page does not render otherwise."""
    parts = []
    cov = doc.get("covariance")
    if isinstance(cov, Sequence) and cov and all(isinstance(r, Sequence) for r in cov):
        rows = "".join(
            "<tr>"
            + "".join(
                f'<td class="num">{_e(_f(v, 3) if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}")}</td>'
                if _finite(v) is not None
                else '<td class="num">–</td>'
                for v in row
            )
            + "</tr>"
            for row in cov
        )
        parts.append(
            "<details><summary>Covariance of the mount (6×6, in the result document's order and units)"
            f'</summary><table class="grid-table">{rows}</table></details>'
        )
    other = {k: v for k, v in doc.items() if k not in _KNOWN_KEYS}
    if other:
        text = json.dumps(other, indent=2, allow_nan=False, default=str)
        parts.append(
            "<details><summary>Other result fields ("
            + _e(", ".join(sorted(other)))
            + f')</summary><pre class="raw">{_e(text)}</pre></details>'
        )
    if not parts:
        return ""
    return '<section id="extra"><h2>Solver details</h2>' + "".join(parts) + "</section>"


__all__ = [
    "diversity_section",
    "escape",
    "extra_section",
    "header",
    "images_section",
    "methods_section",
    "residual_section",
    "scene_section",
    "script_json",
    "summary",
    "warnings_section",
]
