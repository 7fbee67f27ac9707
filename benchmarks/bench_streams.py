"""Time offset between unsynchronised robot and camera streams, estimated with the mount.

Run: .venv/bin/python benchmarks/bench_streams.py [--quick] [--out FILE]
Writes benchmarks/results/bench_streams.md (or FILE).

1. Accuracy against the true offset: simulated streams (tests/helpers/streams_sim.py:
   `make_streams`, 20 s, tracker poses at 10 Hz with 1 mrad / 1 mm white noise, written to CSV)
   and simulated bags (tests/helpers/rosbag_sim.py: `write_sim_bag`, a tracker's TF at 10 Hz,
   or rendered images at 4 Hz), each with a known offset written into the camera stamps and
   its own noise seed (one seed per row, `SIM_SEED0 + k`, `TRACKER_SEED0 + k`,
   `IMAGE_SEED0 + k`; no test uses them), each solved as a user would (`import streams` /
   `import rosbag --estimate-time-offset`, then `calibrate_dataset`, the code behind
   `handeye solve`). Error = estimate minus the true offset. The headline is the largest and
   the RMS error over these rows.
2. Shift equivariance on ETH ASL's simulated arm (`../shared/data/eth_asl_streams/robot_arm_sim`,
   no true offset ships with it): an offset added to the camera stream's stamps; the score is
   estimate(shift) - estimate(0) - shift, which tests that a shift moves the estimate by the
   shift, not that the estimate is right. The absolute estimate is reported as it is.
3. Honesty of the std: simulated streams, mean of ((estimate - truth) / std)^2 over seeded trials
   (1 = honest), and the two halves of each ETH run against each other.
4. The real ETH arm (SR300): the offset with its std, and the mount with and without offset
   estimation (same import, `--estimate-time-offset` or not).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from stamp import commit

from handeye.calibration import calibrate_dataset
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.data.streams import inverted, read_pose_stream, write_pose_stream
from handeye.geometry import Pose, rpy_from_matrix
from handeye.io.importers.streams import import_streams
from handeye.io.results import calibration_document
from handeye.solvers.time_offset import estimate_time_offset

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from helpers.rosbag_sim import TARGET, write_sim_bag  # noqa: E402 (tests/ on the path first)
from helpers.streams_sim import make_streams, write_streams  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "bench_streams.md"
ETH = ROOT.parent / "shared" / "data" / "eth_asl_streams"
SIM = (ETH / "robot_arm_sim/robot_arm_sim_hand.csv", ETH / "robot_arm_sim/robot_arm_sim_camera.csv")
REAL = (
    ETH / "robot_arm_real/robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv",
    ETH / "robot_arm_real/robot_arm_complete_bag_color_and_ir_target_ir.csv",
)
OFFSETS_S = (-0.1, -0.075, -0.05, -0.025, 0.0, 0.025, 0.05, 0.075, 0.1)
BAG_OFFSETS_S = (-0.1, -0.05, 0.0, 0.05, 0.1)
IMAGE_BAG_OFFSETS_S = (-0.1, 0.0, 0.1)
MC_TRIALS = 20
SIM_SEED0 = 500
TRACKER_SEED0 = 600
IMAGE_SEED0 = 700
"""First noise seeds of the rows scored against the truth (row k: seed + k)."""


def _solve_streams(robot: Path, camera: Path, out: Path, *, estimate: bool) -> Any:
    import_streams(robot, camera, out, estimate_time_offset=estimate)
    return calibrate_dataset(load_dataset(out))


def _shifted_csv(camera: Path, shift_s: float, out: Path) -> Path:
    stream = read_pose_stream(camera)
    moved = dataclasses.replace(stream, times_s=stream.times_s + shift_s)
    return write_pose_stream(moved, out)


def eth_sim_rows(work: Path, offsets: tuple[float, ...]) -> tuple[list[str], tuple[float, float]]:
    """Shift equivariance on the ETH sim pair; also its absolute estimate (ms) and std."""
    rows = []
    base = None
    for shift in offsets:
        camera = _shifted_csv(SIM[1], shift, work / f"sim_camera_{shift:+.3f}.csv")
        t0 = time.perf_counter()
        cal = _solve_streams(SIM[0], camera, work / f"sim_{shift:+.3f}", estimate=True)
        elapsed = time.perf_counter() - t0
        found = cal.time_offset
        if shift == 0.0:
            base = (found.seconds, found.std_seconds)
        rows.append((shift, found.seconds, found.std_seconds, elapsed))
    assert base is not None
    lines = [
        f"| ETH sim (streams) | {1e3 * s:+.0f} | {1e3 * f:+.2f} | {1e3 * (f - base[0] - s):+.3f} | "
        f"{1e3 * sd:.2f} | {t:.1f} |"
        for s, f, sd, t in rows
    ]
    return lines, base


def sim_stream_rows(
    work: Path, offsets: tuple[float, ...]
) -> list[tuple[str, float, float, float, float, int]]:
    """Simulated streams with a known offset, one noise seed per offset, imported as CSV."""
    rows = []
    for k, shift in enumerate(offsets):
        seed = SIM_SEED0 + k
        sim = make_streams(rng=np.random.default_rng(seed), offset_s=shift, duration_s=20.0)
        robot, camera = write_streams(sim, work / f"simstreams_{k}")
        t0 = time.perf_counter()
        import_streams(
            robot,
            camera,
            work / f"simstreams_{k}_set",
            camera_stream="camera_T_target",
            estimate_time_offset=True,
        )
        cal = calibrate_dataset(load_dataset(work / f"simstreams_{k}_set"))
        elapsed = time.perf_counter() - t0
        found = cal.time_offset
        rows.append(
            ("sim streams, tracker 10 Hz", shift, found.seconds, found.std_seconds, elapsed, seed)
        )
    return rows


def bag_rows(
    work: Path, offsets: tuple[float, ...], *, images: bool
) -> list[tuple[str, float, float, float, float, int]]:
    """Simulated bags with a known offset, one noise seed per offset."""
    from handeye.ros.bag import RosbagOptions, import_rosbag

    options = RosbagOptions(
        base_frame="base_link",
        flange_frame="tool0",
        estimate_time_offset=True,
        **(
            {"image_topic": "/camera/image_raw", "camera_info_topic": "/camera/camera_info"}
            if images
            else {"tracker_frame": "camera_optical_frame", "target_frame": "tag_20"}
        ),
    )
    rows = []
    for k, shift in enumerate(offsets):
        seed = (IMAGE_SEED0 if images else TRACKER_SEED0) + k
        folder = work / f"bag_{'img' if images else 'trk'}_{shift:+.3f}"
        folder.mkdir()
        bag = write_sim_bag(
            folder / "run.bag",
            version=1,
            rng=np.random.default_rng(seed),
            n_moments=8,
            tracker=not images,
            encoding="mono8" if images else None,
            camera_time_offset_s=shift,
        )
        t0 = time.perf_counter()
        import_rosbag(bag.path, folder / "set", options=options, target=TARGET if images else None)
        cal = calibrate_dataset(load_dataset(folder / "set"))
        elapsed = time.perf_counter() - t0
        found = cal.time_offset
        label = "sim bag, images 4 Hz" if images else "sim bag, tracker 10 Hz"
        rows.append((label, shift, found.seconds, found.std_seconds, elapsed, seed))
    return rows


def _truth_line(row: tuple[str, float, float, float, float, int]) -> str:
    label, shift, found, std, elapsed, seed = row
    return (
        f"| {label} | {seed} | {1e3 * shift:+.0f} | {1e3 * found:+.3f} | "
        f"{1e3 * (found - shift):+.3f} | {1e3 * std:.3f} | {(found - shift) / std:+.1f} | "
        f"{elapsed:.1f} |"
    )


def _headline(rows: list[tuple[str, float, float, float, float, int]]) -> str:
    err = np.array([r[2] - r[1] for r in rows])
    z = err / np.array([r[3] for r in rows])
    worst = rows[int(np.argmax(np.abs(err)))]
    return (
        f"**Against the true offset, over {len(rows)} independent noise seeds (one per row "
        f"below): largest error {1e3 * float(np.max(np.abs(err))):.3f} ms ({worst[0]}, "
        f"{1e3 * worst[1]:+.0f} ms added), RMS error {1e3 * float(np.sqrt(np.mean(err**2))):.3f} "
        f"ms, largest |error| / std {float(np.max(np.abs(z))):.1f}.** These are simulations; the "
        "real and ETH sim pairs have no known offset (their rows below are not accuracy)."
    )


def honesty_rows(trials: int) -> list[str]:
    rows = []
    for duration_s in (8.0, 20.0):
        z = []
        n_frames = 0
        for seed in range(trials):
            rng = np.random.default_rng(seed)
            truth = float(rng.uniform(-0.1, 0.1))
            sim = make_streams(rng=rng, offset_s=truth, duration_s=duration_s)
            found = estimate_time_offset(
                sim.robot, sim.camera.times_s, sim.camera_T_target, setup=Setup.EYE_IN_HAND
            )
            z.append((found.seconds - truth) / found.std_seconds)
            n_frames = found.n_frames
        rows.append(
            f"| simulated streams, {n_frames} frames, {trials} trials | "
            f"{float(np.mean(np.square(z))):.2f} | {float(np.max(np.abs(z))):.1f} |"
        )
    return rows


def halves_rows() -> list[str]:
    rows = []
    for name, (robot_csv, camera_csv) in (("ETH sim", SIM), ("ETH real", REAL)):
        robot = read_pose_stream(robot_csv)
        camera = inverted(read_pose_stream(camera_csv))
        n = len(camera)
        found = []
        for part in (np.arange(0, n // 2, 4), np.arange(n // 2, n, 4)):
            poses = [Pose.from_quat_xyzw(camera.quat_xyzw[i], camera.translations[i]) for i in part]
            found.append(
                estimate_time_offset(robot, camera.times_s[part], poses, setup=Setup.EYE_IN_HAND)
            )
        a, b = found
        z = (a.seconds - b.seconds) / math.hypot(a.std_seconds, b.std_seconds)
        rows.append(
            f"| {name}: first vs second half (every 4th row) | {1e3 * a.seconds:+.2f} ± "
            f"{1e3 * a.std_seconds:.2f} | {1e3 * b.seconds:+.2f} ± {1e3 * b.std_seconds:.2f} | "
            f"{z:+.1f} |"
        )
    return rows


def _mount_row(label: str, cal: Any) -> str:
    doc = calibration_document(cal)
    t = 1e3 * cal.mount.translation
    rpy = np.degrees(rpy_from_matrix(cal.mount.rotation))
    st, sr = doc["std"]["translation_mm"], doc["std"]["rotation_deg"]
    res = doc["residuals"]["summary"]
    offset = (
        f"{1e3 * cal.time_offset.seconds:+.2f} ± {1e3 * cal.time_offset.std_seconds:.2f}"
        if cal.time_offset is not None
        else "0 (assumed)"
    )
    used = sum(1 for s in cal.frames if s.used)
    return (
        f"| {label} | {offset} | {t[0]:.2f}, {t[1]:.2f}, {t[2]:.2f} | "
        f"{st[0]:.2f}, {st[1]:.2f}, {st[2]:.2f} | {rpy[0]:.3f}, {rpy[1]:.3f}, {rpy[2]:.3f} | "
        f"{sr[0]:.3f}, {sr[1]:.3f}, {sr[2]:.3f} | {res['translation_mean_mm']:.2f} / "
        f"{res['rotation_mean_deg']:.3f} | {used}/{len(cal.frames)} |"
    )


def real_rows(work: Path) -> tuple[list[str], str]:
    without = _solve_streams(*REAL, work / "real_plain", estimate=False)
    with_offset = _solve_streams(*REAL, work / "real_offset", estimate=True)
    diff = without.mount.inverse() @ with_offset.mount
    note = (
        f"The two mounts differ by {1e3 * float(np.linalg.norm(diff.translation)):.2f} mm and "
        f"{math.degrees(float(np.linalg.norm(diff.rotvec))):.3f} deg."
    )
    return [
        _mount_row("without offset estimation", without),
        _mount_row("with --estimate-time-offset", with_offset),
    ], note


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=RESULTS, help="section to write")
    parser.add_argument(
        "--quick", action="store_true", help="3 offsets, one bag of each kind, 3 trials (a check)"
    )
    args = parser.parse_args()
    if args.quick:
        offsets, bags, image_bags, trials = (-0.05, 0.0, 0.05), (0.05,), (-0.1,), 3
    else:
        offsets, bags, image_bags, trials = OFFSETS_S, BAG_OFFSETS_S, IMAGE_BAG_OFFSETS_S, MC_TRIALS
    command = ".venv/bin/python benchmarks/bench_streams.py" + (" --quick" if args.quick else "")
    if args.out.resolve() != RESULTS.resolve():
        command += f" --out {args.out}"
    logging.getLogger("handeye").setLevel(logging.ERROR)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        truth_rows = (
            sim_stream_rows(work, offsets)
            + bag_rows(work, bags, images=False)
            + bag_rows(work, image_bags, images=True)
        )
        equivariance, (eth_zero, eth_zero_std) = eth_sim_rows(work, offsets)
        honesty = honesty_rows(trials) + halves_rows()
        real, note = real_rows(work)
    lines = [
        "## Time offset of unsynchronised streams (bench_streams)\n",
        f"Command: `{command}` at commit {commit()}. Offsets are camera clock minus",
        "robot clock; every case runs the import and `calibrate_dataset` (what `handeye solve`",
        "runs); ETH streams imported with the defaults (at most 300 frames, about 7.5 Hz).\n",
        _headline(truth_rows) + "\n",
        "### Accuracy: estimate against the true offset\n",
        "Each row is its own simulation with its own noise seed (sim streams: `make_streams`, "
        "20 s, 1 mrad / 1 mm tracker noise, imported from CSV; bags: `write_sim_bag`, 8 still "
        "moments, whose scene and views also follow the seed). Error = estimate - true offset.\n",
        "| streams | seed | true offset ms | estimate ms | error ms | std ms | error / std | "
        "import + solve s |",
        "|---|---|---|---|---|---|---|---|",
        *(_truth_line(r) for r in truth_rows),
        "",
        "### Shift equivariance on the ETH sim pair (not accuracy)\n",
        "The ETH sim pair ships no true offset. A known shift is added to its camera stamps; the",
        "score is estimate(shift) - estimate(0) - shift: it shows that a shift moves the estimate",
        "by the shift, and says nothing about whether estimate(0) is right.\n",
        "| streams | added ms | estimate ms | estimate(shift) - estimate(0) - shift, ms | std ms "
        "| import + solve s |",
        "|---|---|---|---|---|---|",
        *equivariance,
        "",
        f"Absolute estimate on the ETH sim pair as it is (nothing added): {1e3 * eth_zero:+.2f} "
        f"± {1e3 * eth_zero_std:.2f} ms. Its true offset is unknown; were it 0, the error would "
        f"be {1e3 * abs(eth_zero):.2f} ms.\n",
        "### Is the std honest?\n",
        "| case | mean z^2 (1 = honest) | max abs z |",
        "|---|---|---|",
        *honesty[:2],
        "",
        "| case | first half ms | second half ms | difference / combined std |",
        "|---|---|---|---|",
        *honesty[2:],
        "",
        "The std is the larger of the fit's (inflated for lag-1 autocorrelation) and a",
        "delete-a-block jackknife over 8 spans of time. Read the halves of the ETH sim run",
        "against the table: when they disagree by a few sigma, errors are correlated over",
        "longer than a block and the std there is a lower bound.\n",
        "### Real ETH arm (SR300): the mount with and without offset estimation\n",
        "| run | offset ms | flange_T_camera mm | std mm | rpy deg | std deg | "
        "consistency mean mm / deg | frames |",
        "|---|---|---|---|---|---|---|---|",
        *real,
        "",
        note,
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    sys.stdout.write("\n".join(lines))


if __name__ == "__main__":
    main()
