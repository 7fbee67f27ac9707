"""The local-module files: meta.json lists the registered models, the scripts are runnable."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import pytest
from viam.resource.registry import Registry

import handeye.viam.module.service  # noqa: F401 - registers the models

REPO = Path(__file__).resolve().parents[2]


def _anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = heading.strip().lower().replace("`", "")
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def test_packaging_meta_json_lists_every_registered_model():
    meta = json.loads((REPO / "meta.json").read_text())
    listed = {f"{m['api']}/{m['model']}" for m in meta["models"]}
    registered = {
        k for k in Registry.REGISTERED_RESOURCE_CREATORS() if ":handeye:" in f":{k.split('/')[1]}"
    }
    assert listed == registered
    assert len(listed) == 4
    assert meta["entrypoint"] == "run.sh"


def test_packaging_markdown_links_point_at_headings():
    meta = json.loads((REPO / "meta.json").read_text())
    doc = (REPO / "docs" / "viam.md").read_text()
    anchors = {_anchor(line.lstrip("#")) for line in doc.splitlines() if line.startswith("#")}
    for model in meta["models"]:
        path, _, anchor = model["markdown_link"].partition("#")
        assert path == "docs/viam.md"
        assert anchor in anchors, anchor


@pytest.mark.parametrize("script", ["run.sh", "setup.sh"])
def test_packaging_scripts_are_executable_shell(script):
    path = REPO / script
    assert os.access(path, os.X_OK)
    assert subprocess.run(["bash", "-n", str(path)], check=False).returncode == 0
    text = path.read_text()
    if script == "run.sh":
        assert 'exec venv/bin/python -m handeye.viam "$@"' in text
    else:
        assert "constraints.txt" in text
        assert ".[viam]" in text
