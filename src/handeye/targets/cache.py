"""Detections cached beside the images, so that no command detects an image twice.

A data set folder keeps `.handeye/detections.json`: one entry per image, keyed by the SHA-256
of the image file's bytes and of the detector settings (the target's definition, this cache's
format version and OpenCV's version). A changed image or target changes the key, so a stale
entry is never used; entries no longer used are dropped when the cache is written. Failures
are cached too (with their reason), since detecting them again gives the same answer.

`detect_images_cached` is `detect_images` with the cache in front: hits are answered from the
file, misses detected (in parallel) and written back atomically. A folder that cannot be
written (a read-only copy of a data set) just goes without the cache.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from handeye.files import atomic_write_text
from handeye.targets.base import Target
from handeye.targets.detect_many import DetectionOutcome, ImageSource, detect_images

logger = logging.getLogger(__name__)

CACHE_DIR = ".handeye"
"""Folder inside a data set that holds the cache."""

CACHE_FILE = "detections.json"
CACHE_FORMAT = "handeye.detections/1"
"""Bump when the detectors change what they return (the key includes it)."""

_CHUNK = 1 << 20


def _file_digest(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def detector_key(target: Target) -> str:
    """The part of every key that says how images were detected."""
    spec = json.dumps(
        {"target": target.as_dict(), "format": CACHE_FORMAT, "opencv": cv2.__version__},
        sort_keys=True,
    )
    return hashlib.sha256(spec.encode()).hexdigest()[:16]


def _outcome_entry(outcome: DetectionOutcome) -> dict[str, Any]:
    entry: dict[str, Any] = {"size": list(outcome.image_size) if outcome.image_size else None}
    if outcome.detection is None:
        entry["reason"] = outcome.reason
    else:
        entry["ids"] = outcome.detection.ids.tolist()
        entry["pixels"] = outcome.detection.pixels.tolist()
    return entry


def _entry_outcome(target: Target, index: int, entry: Mapping[str, Any]) -> DetectionOutcome:
    size = entry.get("size")
    image_size = (int(size[0]), int(size[1])) if size else None
    if "ids" not in entry:
        return DetectionOutcome(
            index, None, str(entry.get("reason") or "target not found"), image_size
        )
    detection = target.detection_from_corners(
        np.asarray(entry["ids"], dtype=np.int64), np.asarray(entry["pixels"], dtype=np.float64)
    )
    return DetectionOutcome(index, detection, None, image_size)


def _read(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(doc, dict) or doc.get("format") != CACHE_FORMAT:
        return {}
    entries = doc.get("entries")
    return entries if isinstance(entries, dict) else {}


def _write(path: Path, entries: Mapping[str, Any]) -> None:
    text = json.dumps({"format": CACHE_FORMAT, "entries": entries}, separators=(",", ":"))
    try:
        atomic_write_text(path, text + "\n")
    except OSError as err:
        logger.debug("detection cache not written (%s): %s", path, err)


def cached_success(target: Target, image: ImageSource, *, cache_folder: Path | None) -> bool:
    """True when the cache holds a successful detection of `image` with this target."""
    if (
        cache_folder is None
        or not isinstance(image, str | os.PathLike)
        or not Path(image).is_file()
    ):
        return False
    entries = _read(Path(cache_folder) / CACHE_DIR / CACHE_FILE)
    entry = entries.get(f"{_file_digest(Path(image))[:32]}:{detector_key(target)}")
    return isinstance(entry, Mapping) and "ids" in entry


def detect_images_cached(
    target: Target,
    images: Sequence[ImageSource],
    *,
    cache_folder: Path | None,
    workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[DetectionOutcome, ...]:
    """`detect_images` with the data set's detection cache in front (module docstring).

    Args:
        target: The calibration target.
        images: Image file paths (arrays are detected, never cached), in frame order.
        cache_folder: The data set folder (its `.handeye/` holds the cache); None: no cache.
        workers: Detection threads for the images not in the cache.
        progress: Called as progress(done, total), cache hits counted at once.

    Returns:
        One outcome per image, in input order, as `detect_images` returns them.
    """
    if cache_folder is None:
        return detect_images(target, images, workers=workers, progress=progress)
    path = Path(cache_folder) / CACHE_DIR / CACHE_FILE
    entries = _read(path)
    detector = detector_key(target)
    keys: list[str | None] = []
    for source in images:
        if isinstance(source, str | os.PathLike) and Path(source).is_file():
            keys.append(f"{_file_digest(Path(source))[:32]}:{detector}")
        else:
            keys.append(None)
    outcomes: dict[int, DetectionOutcome] = {}
    for i, key in enumerate(keys):
        if key is not None and key in entries:
            outcomes[i] = _entry_outcome(target, i, entries[key])
    missing = [i for i in range(len(keys)) if i not in outcomes]
    total, hits = len(keys), len(outcomes)

    def shifted(done: int, _: int) -> None:
        if progress is not None:
            progress(hits + done, total)

    fresh = detect_images(target, [images[i] for i in missing], workers=workers, progress=shifted)
    for i, outcome in zip(missing, fresh, strict=True):
        outcomes[i] = DetectionOutcome(i, outcome.detection, outcome.reason, outcome.image_size)
    logger.info("detection cache: %d of %d images answered from %s", hits, total, path)
    current = {key: entries.get(key) for key in keys if key is not None}
    for i in missing:
        key = keys[i]
        if key is not None:
            current[key] = _outcome_entry(outcomes[i])
    if (missing and any(keys[i] is not None for i in missing)) or set(current) != set(entries):
        _write(path, current)
    return tuple(outcomes[i] for i in range(total))


__all__ = [
    "CACHE_DIR",
    "CACHE_FILE",
    "CACHE_FORMAT",
    "cached_success",
    "detect_images_cached",
    "detector_key",
]
