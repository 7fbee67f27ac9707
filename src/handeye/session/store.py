"""The session folder: a valid data set at every moment plus `session.json` to resume from.

```
FOLDER/
  dataset.json      handeye.dataset/1, written with the first kept frame, one frame per keep
  images/000.png    one image per kept image frame, written before the frame enters dataset.json
  session.json      handeye.session/1 (`handeye.session.state`): settings, every attempt
```

`SessionStore` writes frame by frame. Write order (each file replaced atomically): image,
then `dataset.json`, then `session.json`. Each kept frame also records its `plan_index` and
plan entry in its own `meta`, so a stop between the last two writes is repaired when the
folder is opened again (`SessionStore.open`) from `dataset.json` alone: nothing taken is lost
and no plan entry is taken twice.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from handeye._arrays import checked_integer
from handeye._types import Image
from handeye.camera import CameraModel
from handeye.data import DATASET_FILE, Dataset, Frame, append_frame, load_dataset, save_dataset
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.session.devices import SkipReason
from handeye.session.observers import Observation
from handeye.session.plan import PlanEntry, entry_from_dict, entry_to_dict
from handeye.session.state import (
    SESSION_FILE,
    Attempt,
    SessionState,
    read_state,
    write_state,
)

logger = logging.getLogger(__name__)

IMAGES_DIR = "images"
CREATED_BY = "handeye.session"


def image_name(frame_index: int) -> str:
    """Relative path of a kept frame's image inside the session folder."""
    return f"{IMAGES_DIR}/{frame_index:03d}.png"


def write_image(folder: Path, frame_index: int, image: Image) -> str:
    """Encode `image` as PNG into the session folder atomically; return its relative path.

    Raises:
        InvalidInputError: If the image cannot be encoded.
    """
    import cv2

    from handeye.files import atomic_write_bytes

    ok, buffer = cv2.imencode(".png", image)
    if not ok:
        msg = f"frame {frame_index}: expected an image OpenCV can encode as PNG, got shape {image.shape}"
        raise InvalidInputError(msg)
    name = image_name(frame_index)
    atomic_write_bytes(folder / name, buffer.tobytes())
    return name


def frame_plan_index(frame: Frame, index: int) -> int:
    """The plan entry a kept frame came from (from its `meta`).

    Raises:
        InvalidInputError: If the frame carries no plan index (not written by a session).
    """
    return checked_integer(
        frame.meta.get("plan_index"),
        where=f"{DATASET_FILE}: frame {index}",
        expected="meta.plan_index (an integer written by the capture session)",
    )


def frame_entry(frame: Frame, index: int) -> PlanEntry:
    """The plan entry recorded in a kept frame's `meta`."""
    return entry_from_dict(frame.meta, f"{DATASET_FILE}: frame {index}: meta")


def _check_fresh(folder: Path) -> None:
    if folder.exists() and not folder.is_dir():
        msg = f"session folder: expected a folder, got the file {folder}"
        raise InvalidInputError(msg)
    for name in (SESSION_FILE, DATASET_FILE):
        if (folder / name).exists():
            msg = (
                f"session folder: {folder} already holds {name}; resume that session or choose "
                f"an empty folder"
            )
            raise InvalidInputError(msg)


def _mismatch(folder: Path, text: str) -> InvalidInputError:
    return InvalidInputError(f"session folder {folder}: {text}; the folder was edited by hand")


def _reconciled(state: SessionState, dataset: Dataset | None) -> SessionState:
    """Match `session.json` with `dataset.json`; add kept frames the session file missed."""
    folder = state.folder
    frames = () if dataset is None else dataset.frames
    attempts = list(state.attempts)
    kept = [a for a in attempts if a.kept]
    if len(kept) > len(frames):
        text = (
            f"{SESSION_FILE} records {len(kept)} kept frames but {DATASET_FILE} holds {len(frames)}"
        )
        raise _mismatch(folder, text)
    for index, (attempt, frame) in enumerate(zip(kept, frames, strict=False)):
        if attempt.frame_index != index or frame_plan_index(frame, index) != attempt.plan_index:
            text = (
                f"frame {index} of {DATASET_FILE} does not match the kept attempt of plan entry "
                f"{attempt.plan_index} in {SESSION_FILE}"
            )
            raise _mismatch(folder, text)
    for index in range(len(kept), len(frames)):
        # Written to dataset.json, stopped before session.json: recover the attempt.
        plan_index = frame_plan_index(frames[index], index)
        if plan_index != len(attempts):
            msg = (
                f"session folder {folder}: frame {index} comes from plan entry {plan_index}, "
                f"expected {len(attempts)} (the next one {SESSION_FILE} has no outcome for)"
            )
            raise InvalidInputError(msg)
        entry = frame_entry(frames[index], index)
        attempts.append(Attempt(plan_index=plan_index, entry=entry, frame_index=index))
        logger.info("session %s: recovered kept frame %d from %s", folder, index, DATASET_FILE)
    camera = state.camera if dataset is None else dataset.camera
    return dataclasses.replace(state, attempts=tuple(attempts), camera=camera)


class SessionStore:
    """A session folder being written (see the module docstring).

    Build with `create` (a new folder) or `open` (an existing session); every method that
    records an attempt writes it to disk before it returns.
    """

    def __init__(self, state: SessionState, dataset: Dataset | None) -> None:
        self.state = state
        self.dataset = dataset

    @staticmethod
    def check_new(folder: Path | str) -> None:
        """Check that a new session can start in `folder` (before any robot moves).

        Raises:
            InvalidInputError: If it is a file or already holds a session or a data set.
        """
        _check_fresh(Path(folder))

    @classmethod
    def create(cls, state: SessionState) -> SessionStore:
        """Start a session in `state.folder` (created; must hold no session or data set).

        Raises:
            InvalidInputError: If the folder is a file or already holds a session or data set.
        """
        _check_fresh(state.folder)
        state.folder.mkdir(parents=True, exist_ok=True)
        write_state(state)
        return cls(state, None)

    @classmethod
    def open(cls, folder: Path | str) -> SessionStore:
        """Open an existing session folder, repairing a stop between the last two writes.

        Raises:
            InvalidInputError: If the folder holds no valid session or its files disagree.
        """
        state = read_state(folder)
        dataset = None
        if (state.folder / DATASET_FILE).is_file():
            dataset = load_dataset(state.folder)
            state.setup.require(
                dataset.setup,
                where=str(state.folder / DATASET_FILE),
                because=f"as in {SESSION_FILE}",
            )
        return cls(_reconciled(state, dataset), dataset)

    @property
    def frames(self) -> tuple[Frame, ...]:
        """The kept frames, in data set order."""
        return () if self.dataset is None else self.dataset.frames

    def update(self, **changes: Any) -> None:
        """Change settings of the state (e.g. a resumed session's limits) and write it."""
        self.state = dataclasses.replace(self.state, **changes)
        write_state(self.state)

    def skip(
        self,
        plan_index: int,
        entry: PlanEntry,
        reason: SkipReason,
        detail: str,
        failures: int = 0,
    ) -> Attempt:
        """Record a plan entry that produced no frame."""
        logger.info("plan entry %d skipped (%s): %s", plan_index, reason.value, detail)
        attempt = Attempt(
            plan_index=plan_index,
            entry=entry,
            reason=reason,
            detail=" ".join(detail.split()),
            camera_failures=failures,
        )
        self._record(attempt)
        return attempt

    def keep(
        self,
        plan_index: int,
        entry: PlanEntry,
        *,
        base_T_flange: Pose,
        joints_rad: tuple[float, ...] | None,
        observation: Observation,
        camera: CameraModel | None,
        failures: int = 0,
    ) -> Attempt:
        """Write a kept frame (image, then `dataset.json`), then record its attempt.

        Args:
            plan_index: The plan entry's position.
            entry: The plan entry.
            base_T_flange: The pose the robot reported, metres.
            joints_rad: The joints the robot reported, radians (None: not reported).
            observation: What was observed.
            camera: Intrinsics stored when this is the first frame (later ones keep the data
                set's).
            failures: Failed captures retried at this stop.
        """
        index = len(self.frames)
        image = None
        if observation.image is not None:
            image = write_image(self.state.folder, index, observation.image)
        frame = Frame(
            base_T_flange=base_T_flange,
            image=image,
            camera_T_target=observation.camera_T_target,
            name=f"{index:03d}",
            joints_rad=joints_rad,
            meta={"plan_index": plan_index, **entry_to_dict(entry), **observation.meta},
        )
        self._write_frame(frame, camera)
        logger.info("plan entry %d kept as frame %d", plan_index, index)
        attempt = Attempt(
            plan_index=plan_index, entry=entry, frame_index=index, camera_failures=failures
        )
        self._record(attempt)
        return attempt

    def _write_frame(self, frame: Frame, camera: CameraModel | None) -> None:
        state = self.state
        if self.dataset is None:
            meta: Mapping[str, Any] = {
                "created_by": CREATED_BY,
                "session": SESSION_FILE,
                **state.dataset_meta,
            }
            dataset = Dataset(
                setup=state.setup,
                target=state.target,
                camera=camera,
                frames=(frame,),
                robot=state.robot,
                root=state.folder,
                meta=meta,
            )
            self.state = dataclasses.replace(state, camera=camera)
            save_dataset(dataset, state.folder)
            self.dataset = dataset
        else:
            # From the file, as a reader sees it (not the copy in memory).
            self.dataset = append_frame(state.folder, frame)

    def _record(self, attempt: Attempt) -> None:
        self.state = dataclasses.replace(self.state, attempts=(*self.state.attempts, attempt))
        write_state(self.state)


__all__ = [
    "CREATED_BY",
    "IMAGES_DIR",
    "SessionStore",
    "frame_entry",
    "frame_plan_index",
    "image_name",
    "write_image",
]
