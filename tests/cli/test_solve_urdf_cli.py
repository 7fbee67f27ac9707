"""The arm-demos workflow: `handeye import npz` then `handeye solve --method all --urdf`."""

from __future__ import annotations

import re

import numpy as np

from handeye.cli.main import main
from handeye.sim.synthetic import SceneConfig, make_scene

ORIGIN = re.compile(r'<origin xyz="[-0-9. ]+" rpy="[-0-9. ]+" />')


def test_solve_urdf_prints_an_origin_per_method(tmp_path, capsys):
    scene = make_scene(SceneConfig(pixel_noise_px=0.0, n_frames=12), rng=np.random.default_rng(11))
    arm = np.array([p.as_matrix() for p in scene.base_T_flange])
    tag = np.array([p.as_matrix() for p in scene.camera_T_target_true])
    npz = tmp_path / "calib_samples.npz"
    np.savez(
        npz,
        arm_rotations=arm[:, :3, :3],
        arm_translations=arm[:, :3, 3:4],
        tag_rotations=tag[:, :3, :3],
        tag_translations=tag[:, :3, 3:4],
    )
    assert main(["-q", "import", "npz", str(npz), str(tmp_path / "set")]) == 0
    capsys.readouterr()
    assert main(["-q", "solve", str(tmp_path / "set"), "--method", "all", "--urdf"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for name in ("TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS"):
        at = next(i for i, line in enumerate(lines) if line.startswith(name))
        assert ORIGIN.search(lines[at + 1]), lines[at : at + 2]
    assert any("agreement" in line for line in lines)
    assert sum(bool(ORIGIN.search(line)) for line in lines) >= 8  # 7 methods + the result
