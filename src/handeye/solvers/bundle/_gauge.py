"""What the data leave open, named from the Jacobian's null space, and the gauge that holds it.

For a degenerate motion class (`handeye.solvers.motion`) some combinations of mount and target
parameters move no observation: the information matrix of the 12 pose parameters (robot exact,
unit noise, the user's priors added) has near-zero eigenvalues there. The test is numerical,
like the identifiability test of `handeye.kinematics.corrections`: after Jacobi scaling, an
eigenvalue below `NULL_EIG_RTOL` times the largest is a direction the data do not determine.

Each open direction is named by the parameter that carries most of it, the mount's preferred
(the user's question is the mount): with rotations about the flange axis `a` (eye-in-hand
SCARA) the direction is `flange_T_camera` along `a` together with `base_T_target` along base z,
named `flange_T_camera.translation_z` with `base_T_target.translation_z` moving with it. That
parameter is then held at its start value by a gauge (a prior of `GAUGE_STD` on it), so the
bundle solves what the data determine with honest standard deviations; the held parameter's
own standard deviation is not a measurement (`BundleResult.std_trans_m` is NaN there).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np

from handeye._types import FloatArray
from handeye.choices import Setup
from handeye.data.priors import ParameterPrior, is_rotation, parameter_index, parameter_names
from handeye.solvers.bundle._lm import Weights, normal_equations
from handeye.solvers.bundle._model import (
    IndexedPrior,
    ModelData,
    ModelState,
    linearize,
    prior_terms,
)
from handeye.solvers.bundle._types import Unobservable
from handeye.solvers.motion import MotionClassification

logger = logging.getLogger(__name__)

NULL_EIG_RTOL = 1e-6
"""Jacobi-scaled eigenvalue (relative to the largest) below which a direction is open.
Measured on the SCARA cell of `handeye.sim.cells.motion_cell` (seed 0, exact corners): 1e-18
for the open direction with exact robot poses, 8e-8 with 0.01 degree of robot rotation noise;
the smallest eigenvalue is 5e-4 once the flange also tilts by 1 degree (sigma) about x and y,
and 6e-4 for the weakest determined direction of the SCARA set itself."""

GAUGE_STD = 1e-9
"""Standard deviation of the gauge that holds an open parameter (metres or radians)."""

PARTNER_MIN = 0.1
"""A parameter moves with an open one when its share of the direction exceeds this."""

OFF_AXIS_MIN = 0.05
"""An open direction is "not a parent-frame axis" when another axis of the same transform
carries more than this of it."""

_PREFERENCE = (3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8)
"""Naming order: mount translations, mount rotations, target translations, target rotations."""

_DESCRIBE = {
    "base_T_target.translation_z": "the height of the target origin in the base frame "
    "(touch it with the tool)",
    "flange_T_target.translation_z": "the target's offset along the flange axis",
    "flange_T_camera.translation_z": "the camera origin's offset along the flange axis",
    "base_T_camera.translation_z": "the camera origin's height in the base frame",
}
"""Plain words for parameters a user measures (others are named as they are)."""

PARENT = {
    "flange_T_camera": "flange",
    "base_T_target": "base",
    "base_T_camera": "base",
    "flange_T_target": "flange",
}
"""The frame each transform's parameters are expressed in."""


def resolve_priors(setup: Setup, priors: Sequence[ParameterPrior]) -> tuple[IndexedPrior, ...]:
    """The priors as global-parameter terms of a setup.

    Raises:
        InvalidInputError: If a prior names a transform the setup does not solve.
    """
    return tuple(
        IndexedPrior(
            index=parameter_index(setup, p.parameter, where=f"prior {p.parameter}"),
            value=p.value,
            std=p.std,
        )
        for p in priors
    )


def open_directions(
    data: ModelData, state: ModelState, priors: Sequence[IndexedPrior]
) -> FloatArray:
    """The directions (12, k) of the pose parameters that no observation or prior constrains."""
    weights = Weights(
        pixel_sigma_px=1.0,
        huber_k=math.inf,
        pose_sigma_rad=1e-3,
        pose_sigma_m=1e-3,
        robot_sigma=(0.0,) * 6,
    )
    neq = normal_equations(data, state, linearize(data, state), weights)
    info = np.array(neq.U[:12, :12])
    if priors:
        info += prior_terms(priors, state.x_R, state.x_t, state.y_R, state.y_t)[0]
    scale = np.sqrt(np.maximum(np.diag(info), 1e-300))
    eigvals, eigvecs = np.linalg.eigh(info / np.outer(scale, scale))
    null = eigvals < NULL_EIG_RTOL * float(eigvals[-1])
    logger.info(
        "pose-parameter information: smallest scaled eigenvalues %s",
        ", ".join(f"{v:.2e}" for v in eigvals[:4]),
    )
    return np.asarray(eigvecs[:, null] / scale[:, None])


def _pick(basis: FloatArray) -> tuple[int, FloatArray, FloatArray]:
    """The parameter carrying most of the open space, its direction, and the space without it."""
    q, _ = np.linalg.qr(basis)
    share = np.linalg.norm(q, axis=1)
    weight = np.array([1.0 if i < 6 else 0.5 for i in range(12)])
    best = max(
        _PREFERENCE, key=lambda i: (round(float(share[i] * weight[i]), 6), -_PREFERENCE.index(i))
    )
    row = q[best]
    direction = q @ row / float(row @ row)
    rest = q - np.outer(q @ row, row) / float(row @ row)
    u, s, _ = np.linalg.svd(rest, full_matrices=False)
    return best, direction, u[:, s > 0.5]


def _why(
    setup: Setup, name: str, direction: FloatArray, partners: Sequence[str], reason: str
) -> str:
    names = parameter_names(setup)
    transform = name.partition(".")[0]
    index = names.index(name)
    block = slice(index - index % 3, index - index % 3 + 3)
    part = direction[block]
    text = f"the robot's motions are {reason}: "
    moving = ", ".join(f"{p} by {direction[names.index(p)]:+.2f}" for p in partners)
    text += (
        f"moving {name} by +1 together with {moving} changes no observation"
        if partners
        else f"moving {name} changes no observation"
    )
    off = [
        k for k in range(3) if k != index % 3 and abs(part[k]) > OFF_AXIS_MIN * abs(part[index % 3])
    ]
    if off:
        unit = part / np.linalg.norm(part)
        vec = ", ".join(f"{v:+.2f}" for v in unit)
        text += (
            f"; the open direction is [{vec}] in the {PARENT[transform]} frame, not a "
            f"{PARENT[transform]} axis ({name} stands for it)"
        )
    return text


def _fix(name: str, partners: Sequence[str], value: float) -> str:
    unit = "degrees" if is_rotation(name) else "metres"
    held = (
        f"{math.degrees(value) + 0.0:.3f} deg"
        if is_rotation(name)
        else f"{round(value * 1e3, 1) + 0.0:.1f} mm"
    )
    measurable = [p for p in partners if p in _DESCRIBE] or list(partners)
    options = [
        f"measure {_DESCRIBE.get(p, p)} and pass --prior {p}=VALUE+-STD ({unit})"
        for p in measurable[:1]
    ]
    options.append(f"give {_DESCRIBE.get(name, name)} as --prior {name}=VALUE+-STD ({unit})")
    return f"{'; or '.join(options)}; without a prior it is held at {held}, not measured"


def gauge_open_directions(
    setup: Setup,
    data: ModelData,
    state: ModelState,
    priors: Sequence[IndexedPrior],
    classification: MotionClassification,
) -> tuple[tuple[IndexedPrior, ...], tuple[Unobservable, ...]]:
    """Gauges for the open directions at the start `state`, and what they hold, named.

    Args:
        setup: Eye-in-hand or eye-to-hand (the parameter names).
        data: The observations (without priors).
        state: The start.
        priors: The user's priors (a direction they fix is not open).
        classification: The motion class (its reason goes into `why`).

    Returns:
        (gauge priors, unobservable parameters), one each per open direction.
    """
    basis = open_directions(data, state, priors)
    names = parameter_names(setup)
    values = np.concatenate([np.zeros(3), state.x_t, np.zeros(3), state.y_t])
    rotvecs = (state.mount.rotvec, state.target_pose.rotvec)
    gauges: list[IndexedPrior] = []
    unobservable: list[Unobservable] = []
    while basis.shape[1]:
        index, direction, basis = _pick(basis)
        value = float(rotvecs[index // 6][index % 3]) if index % 6 < 3 else float(values[index])
        partners = tuple(
            names[k]
            for k in np.argsort(-np.abs(direction))
            if k != index
            and abs(direction[k]) > PARTNER_MIN
            and names[k].partition(".")[0] != names[index].partition(".")[0]
        )
        name = names[index]
        unobservable.append(
            Unobservable(
                parameter=name,
                why=_why(setup, name, direction, partners, classification.reason),
                fix=_fix(name, partners, value),
                moves_with=partners,
                value=value,
            )
        )
        gauges.append(IndexedPrior(index=index, value=value, std=GAUGE_STD))
        logger.warning("%s is not determined by the data: %s", name, unobservable[-1].why)
    return tuple(gauges), tuple(unobservable)


__all__ = [
    "GAUGE_STD",
    "NULL_EIG_RTOL",
    "gauge_open_directions",
    "open_directions",
    "resolve_priors",
]
