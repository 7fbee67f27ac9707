"""Structure of the HTML report on real and synthetic calibrations (no browser needed)."""

from __future__ import annotations

import base64
import copy
import html
import json
import re

import cv2
import numpy as np
import pytest

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.report import render_report, write_report
from handeye.report.html import script_json
from helpers.report_cases import (
    NETWORK_REFERENCE,
    TABB_FRAMES,
    Case,
    industrial_dataset,
    mount_translation_text,
    solve_case,
    synthetic_eye_to_hand,
    tabb_dataset,
)

DATA_URL = re.compile(r'href="data:image/jpeg;base64,([A-Za-z0-9+/=]+)"')


@pytest.fixture(scope="module")
def tabb(tmp_path_factory: pytest.TempPathFactory) -> Case:
    return solve_case(tabb_dataset(tmp_path_factory.mktemp("report-tabb")))


@pytest.fixture(scope="module")
def tabb_html(tabb: Case) -> str:
    return render_report(tabb.document, dataset=tabb.dataset, prepared=tabb.prepared)


@pytest.fixture(scope="module")
def industrial(tmp_path_factory: pytest.TempPathFactory) -> Case:
    return solve_case(industrial_dataset(tmp_path_factory.mktemp("report-industrial")))


@pytest.fixture(scope="module")
def synthetic() -> Case:
    return solve_case(synthetic_eye_to_hand(np.random.default_rng(20240611)))


def scene_of(text: str) -> dict:
    match = re.search(r'<script type="application/json" id="scene-data">(.*?)</script>', text)
    assert match is not None
    return json.loads(match.group(1))


def test_render_report_shows_mount_and_verdict_up_top(tabb: Case, tabb_html: str):
    for axis, value in zip(
        "xyz", mount_translation_text(tabb.document, Setup.EYE_IN_HAND), strict=True
    ):
        assert re.search(rf'id="mount-t{axis}">{re.escape(value)}\b', tabb_html)
    verdict = tabb_html.index('id="verdict"')
    assert verdict < tabb_html.index('id="mount"') < tabb_html.index('id="residuals"')
    assert tabb.document["verdict"]["text"].split(";")[0] in tabb_html
    assert "flange_T_camera" in tabb_html
    assert "base_T_target" in tabb_html


def test_render_report_draws_one_bar_per_frame_with_rejection_reason(tabb: Case, tabb_html: str):
    frames = tabb.document["frames"]
    assert len(frames) == TABB_FRAMES + 1
    assert tabb_html.count('<rect class="bar') == len(frames)
    rejected = [f for f in frames if not f["used"]]
    assert [f["index"] for f in rejected] == [TABB_FRAMES]
    reason = rejected[0]["reason"]
    assert reason
    # Hover text on the bar and the caption below the chart both give the reason.
    assert f"<title>frame {TABB_FRAMES}: not used — " in tabb_html
    assert tabb_html.count(f"frame {TABB_FRAMES}: {reason}") >= 1


def test_render_report_embeds_worst_and_best_frames_with_chain_prediction(
    tabb: Case, tabb_html: str
):
    images = DATA_URL.findall(tabb_html)
    assert len(images) == 4
    for data in images:
        decoded = cv2.imdecode(np.frombuffer(base64.b64decode(data), np.uint8), cv2.IMREAD_COLOR)
        assert decoded is not None
        assert max(decoded.shape[:2]) <= 640
    figures = re.findall(
        r'<figure class="frame-image" data-frame="(\d+)" data-rmse-px="([0-9.e+-]+)">', tabb_html
    )
    assert len(figures) == 4
    per_frame = {f["index"]: f.get("reprojection_rmse_px") for f in tabb.document["frames"]}
    rmse = [float(r) for _, r in figures]
    for (index, _), value in zip(figures, rmse, strict=True):
        # The overlay's predicted corners reproduce the solver's chain RMSE for that frame.
        assert value == pytest.approx(per_frame[int(index)], rel=1e-6)
    used = sorted(v for v in per_frame.values() if v is not None)
    assert rmse[:2] == pytest.approx(used[::-1][:2], rel=1e-6)  # worst first
    assert sorted(rmse[2:]) == pytest.approx(used[:2], rel=1e-6)  # then the best
    assert tabb_html.count('class="err"') == 4 * 48
    assert "worst" in tabb_html
    assert "best" in tabb_html


def test_render_report_references_nothing_on_the_network(tabb_html: str, industrial: Case):
    html_industrial = render_report(
        industrial.document, dataset=industrial.dataset, prepared=industrial.prepared
    )
    for text in (tabb_html, html_industrial):
        assert NETWORK_REFERENCE.search(text) is None
        csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]*)"', text)
        assert csp is not None
        assert "default-src 'none'" in html.unescape(csp.group(1))
        assert not re.search(r"<(?:link|iframe|object|embed)\b", text)


def test_render_report_eye_to_hand_industrial(industrial: Case):
    text = render_report(
        industrial.document, dataset=industrial.dataset, prepared=industrial.prepared, max_images=2
    )
    assert "base_T_camera" in text
    assert "flange_T_target" in text
    for axis, value in zip(
        "xyz", mount_translation_text(industrial.document, Setup.EYE_TO_HAND), strict=True
    ):
        assert re.search(rf'id="mount-t{axis}">{re.escape(value)}\b', text)
    assert text.count('<rect class="bar') == 16
    assert len(DATA_URL.findall(text)) == 2
    # Every closed form, and the bundle's result in a row of its own (the start is not it).
    doc = industrial.document
    assert doc["start_method"] == doc["method"]
    assert len(re.findall(r'<tr class="[a-z]*" data-method="', text)) == len(doc["methods"]) + 1
    assert (
        f'class="chosen" data-method="{doc["result"]}"><td>{doc["result"]}</td><td><b>result</b>'
        in text
    )
    assert (
        f'data-method="{doc["method"]}"><td>{doc["method"]}</td><td>start of the bundle</td>'
        in text
    )
    scene = scene_of(text)
    labels = [label[3] for label in scene["labels"]]
    assert labels.count("camera") == 1
    assert labels.count("target") == 1
    # Base axes + 16 flange axes + 16 target outlines + one camera frustum, at least.
    assert len(scene["segments"]) >= 3 + 16 * 3 + 16 * 4 + 12
    assert industrial.document["diversity"]["feedback"] in text


def test_render_report_corners_only_set_has_no_images_but_bars_and_scene(synthetic: Case):
    text = render_report(synthetic.document, dataset=synthetic.dataset, prepared=synthetic.prepared)
    assert "data:image" not in text
    assert "None of the used frames has an image" in text
    assert text.count('<rect class="bar') == 10
    assert text.count('data-rmse-px="') == 10  # every corners frame has a chain residual
    for axis, value in zip(
        "xyz", mount_translation_text(synthetic.document, Setup.EYE_TO_HAND), strict=True
    ):
        assert f'id="mount-t{axis}">{value}' in text
    assert len(scene_of(text)["segments"]) > 10 * 3


def test_render_report_without_dataset_still_renders_the_result(tabb: Case):
    text = render_report(tabb.document, dataset=None)
    assert "No data set available" in text
    assert "data:image" not in text
    assert text.count('<rect class="bar') == TABB_FRAMES + 1
    assert "Flange poses unavailable" in text
    assert 'data-report-ready="0"' in text  # the script flips it when it has run


def test_render_report_redetects_when_only_the_dataset_is_given(tabb: Case, tabb_html: str):
    text = render_report(tabb.document, dataset=tabb.dataset, max_images=4)
    assert DATA_URL.findall(text) == DATA_URL.findall(tabb_html)


def test_render_report_escapes_document_text(tabb: Case):
    doc = copy.deepcopy(tabb.document)
    evil = "</script><script>alert(1)</script><img src=x onerror=alert(2)>"
    doc["verdict"] = {"level": "CHECK", "text": "CHECK " + evil}
    doc["diagnosis"] = [{"code": evil, "level": "FAIL", "message": evil, "fix": evil}]
    doc["warnings"] = [evil]
    doc["diversity"]["feedback"] = evil
    doc["frames"][0]["reason"] = evil
    doc["methods"]["TSAI"] = {**doc["methods"]["TSAI"], "failed": True, "reason": evil}
    doc["refinement"] = {"note": evil}
    text = render_report(doc, dataset=None)
    assert text.count("</script>") == 2  # the scene data and the page script only
    assert "<img" not in text
    assert "<script>alert" not in text
    assert "&lt;/script&gt;&lt;script&gt;alert(1)" in text
    assert scene_of(text)["radius"] > 0


def test_script_json_cannot_close_the_script_element():
    value = {"a": "</script><!-- & \u2028"}
    text = script_json(value)
    assert "<" not in text
    assert ">" not in text
    assert "&" not in text
    assert "\u2028" not in text
    assert json.loads(text) == value


def test_render_report_shows_std_covariance_and_solver_blocks_when_present(tabb: Case):
    doc = copy.deepcopy(tabb.document)
    doc["std"] = {"rotation_deg": [0.011, 0.022, 0.033], "translation_mm": [0.41, 0.52, 0.63]}
    doc["covariance"] = (np.eye(6) * 1e-6).tolist()
    doc["noise"] = {"pixel_sigma_px": 0.3}
    text = render_report(doc, dataset=None)
    assert re.search(r'id="mount-tx">[-0-9.]+ <span class="std">± 0.41</span>', text)
    assert "± 0.63" in text
    assert "± 0.033" in text
    assert "Covariance of the mount" in text
    assert re.search(r"Other result fields \([^)]*noise", text)
    assert "pixel_sigma_px" in text
    closed_form = {k: v for k, v in tabb.document.items() if k not in ("std", "covariance")}
    plain = render_report(closed_form, dataset=None)
    assert "±" not in plain
    assert "Covariance" not in plain


def test_render_report_rejects_bad_input(tabb: Case):
    with pytest.raises(InvalidInputError, match=r"is a data set .*expected a result"):
        render_report({"format": "handeye.dataset/1"}, dataset=None)
    with pytest.raises(InvalidInputError, match=r"format: expected 'handeye.result/1'"):
        render_report({"format": "other/1"}, dataset=None)
    with pytest.raises(InvalidInputError, match=r"max_images: expected an integer >= 0, got -1"):
        render_report(tabb.document, dataset=None, max_images=-1)


def test_render_report_drops_a_dataset_that_does_not_match(tabb: Case, synthetic: Case):
    text = render_report(tabb.document, dataset=synthetic.dataset)
    assert "The data set has 10 frames but the result lists 13" in text
    assert "data:image" not in text


def test_write_report_writes_the_rendered_page(tmp_path, synthetic: Case):
    out = write_report(synthetic.document, tmp_path / "sub" / "r.html", dataset=None)
    assert out == tmp_path / "sub" / "r.html"
    assert out.read_text(encoding="utf-8") == render_report(synthetic.document, dataset=None)


def test_render_report_without_target_pose_draws_no_target(tabb: Case):
    doc = copy.deepcopy(tabb.document)
    del doc["base_T_target"]
    text = render_report(doc, dataset=tabb.dataset, prepared=tabb.prepared, max_images=1)
    assert 'id="target-pose"' not in text
    assert "target" not in [label[3] for label in scene_of(text)["labels"]]
    # Without the target pose nothing can be predicted: detected corners only.
    assert len(DATA_URL.findall(text)) == 1
    assert 'class="pred"' not in text
