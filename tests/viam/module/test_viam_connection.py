"""The module keeps its parent connection under load while it logs progress (issue 24).

viam-sdk 0.85.1 sends resource-logger records to the parent from its own thread, on the
connection the module's main loop uses for its arm and camera calls. When two threads open
HTTP/2 streams on one connection, one can be given its stream ID, lose the CPU before its
HEADERS frame is written, and the other's higher ID goes out first: the parent closes the
connection ("StreamTerminatedError - Connection lost"). `handeye.viam.module.logs` sends the
records from the module's loop.

The race is made reproducible without changing the module: a `sitecustomize` on the module's
path makes the thread that opens a stream on its connection to the parent sleep 2 ms between
h2 assigning the ID and writing the frame (where a thread switch loses the order), and
shortens the interpreter's thread switch interval; spinning processes keep every core busy,
and each run logs a line per position through the resource logger while it calls the parent.
The parent checks every stream ID the module opens (`StreamOrder`). Without the work-around
the first run loses the connection; with it no stream is out of order.
"""

from __future__ import annotations

import asyncio
import os
from pathlib import Path

import pytest
from module_protocol import StreamOrder, cpu_load, hand_eye_client, module_and_parent

from helpers.viam_parent import REPO
from helpers.viam_sim import make_cell

pytestmark = pytest.mark.slow

N_RUNS = 5
N_VIEWS = 8

WIDER_RACE = """
import pathlib
import sys
import time

from h2.connection import H2Connection

MARKS = pathlib.Path(@MARKS@)
(MARKS / "loaded").touch()  # the test checks that this patch ran in the module's process
sys.setswitchinterval(5e-5)
_begin_new_stream = H2Connection._begin_new_stream


def _begin_and_pause(conn, stream_id, allowed_ids):
    stream = _begin_new_stream(conn, stream_id, allowed_ids)
    if conn.config.client_side:  # a stream the module opens on its parent connection
        (MARKS / "paused").touch()
        time.sleep(0.002)  # given its ID, its HEADERS frame not yet written
    return stream


H2Connection._begin_new_stream = _begin_and_pause
"""
"""The module's `sitecustomize`: a wider window between a stream's ID and its first frame."""


def _wider_race(folder: Path) -> dict[str, str]:
    """The module's environment: `WIDER_RACE` as the `sitecustomize` on its path."""
    folder.mkdir(parents=True, exist_ok=True)
    text = WIDER_RACE.replace("@MARKS@", repr(str(folder)))
    (folder / "sitecustomize.py").write_text(text, encoding="utf-8")
    return {"PYTHONPATH": os.pathsep.join([str(REPO / "src"), str(folder)])}


def _captured_lines(logs: list[str]) -> int:
    return sum(f"captured ({N_VIEWS}/{N_VIEWS} frames)" in line for line in logs)


def test_five_runs_under_cpu_load_keep_the_parent_connection(tmp_path: Path) -> None:
    cell = make_cell(seed=6, n_views=N_VIEWS)
    order = StreamOrder()

    async def scenario() -> None:
        env = _wider_race(tmp_path / "site")
        async with module_and_parent(cell, extra_env=env) as (parent, module, stub, _):
            client = await hand_eye_client(parent, module, stub, cell)
            for run in range(N_RUNS):
                reply = await client.do_command({"run_calibration": True})
                assert reply["run_calibration"]["n_poses_used"] == N_VIEWS, f"run {run + 1}"
            for _ in range(200):  # the last records may still be on their way
                if _captured_lines(parent.logs) == N_RUNS:
                    break
                await asyncio.sleep(0.05)
            # Progress was logged to the parent, a line per position and run.
            assert _captured_lines(parent.logs) == N_RUNS
            assert sum("position 1 captured" in line for line in parent.logs) == N_RUNS

    with order.watching(), cpu_load():
        try:
            asyncio.run(scenario())
        finally:  # shown with a failure: which stream came after a higher one
            print(f"streams opened: {order.opened}; out of order (id, after): {order.violations}")
    # The widened race was in force: the patch loaded in the module and paused its streams.
    assert (tmp_path / "site" / "loaded").is_file()
    assert (tmp_path / "site" / "paused").is_file()
    assert order.opened > N_RUNS * N_VIEWS * 5  # every run's moves, reads, images and log lines
    assert order.violations == []
