"""The doctor's chain fit: wrong PnP branches and a few bad frames do not hide the chain."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from handeye.geometry import Pose
from handeye.solvers.scaled_chain import fit_chain

SEED = 4471
"""Used by no other test."""


def _chain(n: int = 18) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact eye-in-hand data Y = G_i X C_i, and each frame's mirrored (other-branch) C_i."""
    rng = np.random.default_rng(SEED)
    x = Pose.from_rotvec([0.1, -0.2, 0.05], [0.03, -0.05, 0.08])
    y = Pose.from_rotvec([np.pi, 0.0, 0.3], [0.6, 0.1, 0.0])
    g, c, other = [], [], []
    for _ in range(n):
        flange = Pose.from_rotvec(rng.normal(0.0, 0.4, 3), rng.normal([0.5, 0.0, 0.5], 0.1))
        cam = (flange @ x).inverse() @ y
        g.append(flange.as_matrix())
        c.append(cam.as_matrix())
        # the planar ambiguity: the board tilted the other way about the line of sight
        sight = cam.translation / np.linalg.norm(cam.translation)
        normal = cam.rotation[:, 2]
        axis = np.cross(sight, normal)
        tilt = np.arcsin(min(1.0, np.linalg.norm(axis)))
        turn = Rotation.from_rotvec(-2.0 * tilt * axis / np.linalg.norm(axis)).as_matrix()
        mirrored = cam.as_matrix()
        mirrored[:3, :3] = turn @ cam.rotation
        other.append(mirrored)
    return np.array(g), np.array(c), np.array(other)


def test_frames_on_the_wrong_pnp_branch_are_read_on_the_other_when_it_is_offered() -> None:
    g, c, other = _chain()
    wrong = np.arange(len(c)) % 3 == 0  # a third of the frames on the other branch
    given = c.copy()
    given[wrong], swapped = other[wrong], c.copy()
    swapped[wrong] = c[wrong]
    swapped[~wrong] = other[~wrong]  # each frame's other branch, as the doctor offers it
    without = fit_chain(g, given, lever_m=0.5)
    with_other = fit_chain(g, given, lever_m=0.5, other=swapped)
    assert with_other.score_m < 1e-9  # every frame on its right branch: the exact chain
    assert without.score_m > 1e-3
    assert len(with_other.trans_res_m) == len(c)


def test_a_few_frames_far_off_are_left_out_of_the_score() -> None:
    g, c, other = _chain()
    bad = c.copy()
    bad[[2, 9]] = other[[2, 9]]  # two frames on the wrong branch, none offered
    fit = fit_chain(g, bad, lever_m=0.5)
    assert fit.n_frames == len(c)
    assert len(fit.trans_res_m) == len(c) - 2
    assert fit.score_m < 1e-9
