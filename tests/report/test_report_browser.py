"""The report in a real browser: headless Chromium loads it offline and its script runs cleanly.

Needs `/usr/bin/chromium` (Debian's `chromium`; `scripts/ensure-chromium.sh` installs it when
run as root). The test skips, saying so, when no Chromium is installed.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from handeye.choices import Setup
from handeye.report import write_report
from helpers.report_cases import Case, mount_translation_text, solve_case, tabb_dataset

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser")
BROWSER_TIMEOUT_S = 120.0
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-logging=stderr",
    "--v=0",
)


def find_chromium() -> str:
    for name in CHROMIUM_CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    pytest.skip(
        "Chromium not installed (/usr/bin/chromium missing); run scripts/ensure-chromium.sh "
        "as root to install Debian's chromium package"
    )


def run_chromium(chromium: str, profile: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=BROWSER_TIMEOUT_S,
        check=False,
    )


@pytest.fixture(scope="module")
def tabb(tmp_path_factory: pytest.TempPathFactory) -> Case:
    return solve_case(tabb_dataset(tmp_path_factory.mktemp("browser-tabb")))


@pytest.mark.slow
def test_report_browser_runs_script_without_errors_and_shows_mount(tabb: Case, tmp_path):
    chromium = find_chromium()
    page = write_report(tabb.document, tmp_path / "report.html", dataset=tabb.dataset)
    result = run_chromium(chromium, tmp_path / "profile", "--dump-dom", page.as_uri())
    assert result.returncode == 0, result.stderr[-2000:]
    dom = result.stdout
    body = re.search(r"<body[^>]*>", dom)
    assert body is not None, dom[:500]
    assert 'data-report-ready="1"' in body.group(0)
    assert 'data-report-errors=""' in body.group(0), body.group(0)
    # Console messages (script errors, blocked fetches) show up as CONSOLE log lines.
    console = [line for line in result.stderr.splitlines() if ":CONSOLE" in line]
    assert not console, "\n".join(console)
    for axis, value in zip(
        "xyz", mount_translation_text(tabb.document, Setup.EYE_IN_HAND), strict=True
    ):
        assert re.search(rf'id="mount-t{axis}">{re.escape(value)}\b', dom)
    segments = re.search(r'id="scene3d"[^>]*data-segments="(\d+)"', dom)
    assert segments is not None
    assert int(segments.group(1)) > 100
    # The script applied the default x5 gain to the error vectors.
    line = re.search(
        r'<line class="err" x1="([-0-9.]+)"[^>]*x2="([-0-9.]+)"[^>]*data-dx="([-0-9.]+)"', dom
    )
    assert line is not None
    x1, x2, dx = (float(v) for v in line.groups())
    assert x2 == pytest.approx(x1 + 5.0 * dx, abs=1e-2)


@pytest.mark.slow
def test_report_browser_screenshot_is_not_blank(tabb: Case, tmp_path):
    chromium = find_chromium()
    page = write_report(tabb.document, tmp_path / "report.html", dataset=tabb.dataset)
    shot = tmp_path / "shot.png"
    result = run_chromium(
        chromium,
        tmp_path / "profile",
        "--hide-scrollbars",
        "--window-size=1280,2400",
        f"--screenshot={shot}",
        page.as_uri(),
    )
    assert result.returncode == 0, result.stderr[-2000:]
    image = cv2.imread(str(shot), cv2.IMREAD_COLOR)
    assert image is not None
    assert image.shape[:2] == (2400, 1280)
    # Verdict banner (amber or green), blue residual bars and photos: far from uniform.
    assert float(np.std(image)) > 20.0
    assert len(np.unique(image.reshape(-1, 3) // 32, axis=0)) > 20


_OVERFLOW_PROBE = """<script>
window.addEventListener('load', () => setTimeout(() => {
  const out = [];
  document.querySelectorAll('.card').forEach(card => {
    const box = card.getBoundingClientRect();
    card.querySelectorAll('*').forEach(el => {
      const r = el.getBoundingClientRect();
      if (r.width > 0 && (r.right > box.right + 0.5 || r.left < box.left - 0.5)) {
        out.push(card.id + ' ' + el.tagName + ' ' + el.textContent.trim().slice(0, 24));
      }
    });
  });
  document.body.setAttribute('data-overflow', out.length ? out.join(' | ') : 'none');
}, 200));
</script></body>"""


@pytest.mark.slow
@pytest.mark.parametrize("width", [1400, 1024])
def test_report_browser_cards_hold_their_numbers(tabb: Case, tmp_path, width: int):
    """No number, label or quaternion of the mount, target and quality cards crosses its card.

    The pose cards are filled with wide values (hundreds of mm, two-digit stds) so that the
    widest numbers a FAIL report prints are laid out.
    """
    chromium = find_chromium()
    document = dict(tabb.document)
    wide = np.asarray(document["flange_T_camera"], dtype=float)
    wide[:3, 3] = [-0.44368, 0.73512, -0.98765]
    document["flange_T_camera"] = wide.tolist()
    document["std"] = {"translation_mm": [11.37, 10.25, 12.5], "rotation_deg": [1.5] * 3}
    page = write_report(document, tmp_path / "report.html", dataset=tabb.dataset)
    page.write_text(page.read_text().replace("</body>", _OVERFLOW_PROBE))
    result = run_chromium(
        chromium, tmp_path / "profile", f"--window-size={width},1000",
        "--virtual-time-budget=5000", "--dump-dom", page.as_uri(),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    found = re.search(r'data-overflow="([^"]*)"', result.stdout)
    assert found is not None, result.stdout[:500]
    assert found.group(1) == "none"
