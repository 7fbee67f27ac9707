"""Render a planar target as a camera with distortion sees it (grey 8-bit images).

Method: every output pixel's undistorted ray (cached per camera model) meets the target
plane z = 0 through the inverse of the plane's homography `[r1 r2 t]`; the hit point is
looked up in the target's texture (`handeye.targets.render_texture`) with bilinear
interpolation. Anti-aliasing is trilinear mip-mapping: a Gaussian pyramid of the texture
(`cv2.pyrDown`) and, per pixel, the level whose texel spacing matches the pixel footprint
(estimated on a coarse grid), blended between the two nearest levels. Pixels whose ray
misses the board and its margin, or meets the plane behind the camera, get the background
level. Optics and sensor effects (`ImageNoise`) follow.

Conventions:
    `camera_T_target` is the pose of the target in the camera frame (OpenCV camera: x right,
    y down, z forward). Pixel (0, 0) is the centre of the top-left pixel. Texture pixel
    (u, v) = ((x - origin_x) * ppm - 0.5, (y - origin_y) * ppm - 0.5) for target point
    (x, y, 0). Pyramid level L samples the level-0 coordinate t at t / 2**L (pyrDown centres
    output pixel j on input pixel 2 j).
"""

from __future__ import annotations

import functools
import logging
import math
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from handeye._types import Image
from handeye.camera import CameraModel
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.sim.noise import ImageNoise
from handeye.targets.base import Target
from handeye.targets.render import render_texture, target_extent_m

logger = logging.getLogger(__name__)

Float32Array = NDArray[np.float32]
"""Images and ray maps are float32 (what cv2.remap takes)."""

DEFAULT_MARGIN_M = 0.01
"""White border rendered around the target's printed pattern, metres."""

DEFAULT_BACKGROUND_LEVEL = 70
"""Grey level of everything that is not the target."""

TEXTURE_MAX_SIDE_PX = 4096
"""Largest texture side; closer views are magnified from the finest texture allowed."""

TEXTURE_MIN_PPM = 256.0
"""Coarsest texture resolution, pixels per metre."""

TEXTURE_OVERSAMPLING = 2.0
"""Texels per image pixel wanted at the target point closest to the camera."""

TEXTURE_PAD_LEVELS = 6
"""Background padding of the texture, 2**this texels: one texel still at pyramid level 6."""

WINDOW_EDGE_SAMPLES = 32
"""Samples per board edge when bounding the image window the board can cover."""

WINDOW_PAD_PX = 3
"""Pixels added around that window."""

MAX_BLEND_LEVELS = 3
"""Most pyramid levels sampled per frame (pixels needing coarser ones are under-filtered)."""

LEVEL_GRID_STEP_PX = 8
"""Pixel spacing of the grid on which the mip level is estimated."""

UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-9)
"""Iteration limit and pixel tolerance of the per-pixel undistortion (cached per camera)."""

MIN_RAY_DEPTH = 1e-9
"""Smallest 1/depth accepted: rays meeting the plane behind or at infinity get background."""

_FAR = -1.0e7
"""Texture coordinate that is certainly outside every texture (remap gives the border)."""


@functools.lru_cache(maxsize=6)
def _pyramid(
    target: Target, pixels_per_m: float, margin_m: float, background: int
) -> tuple[tuple[Image, ...], float, float, float]:
    """Texture pyramid (uint8, padded with background) and its level-0 placement."""
    texture = render_texture(target, pixels_per_m=pixels_per_m, margin_m=margin_m)
    image = np.asarray(texture.image, dtype=np.uint8)
    ppm = float(texture.pixels_per_m)
    origin = np.asarray(texture.origin_m, dtype=np.float64).reshape(-1)
    n_levels = max(1, int(math.log2(max(image.shape) / 8.0)))
    pad = 2 ** min(n_levels, TEXTURE_PAD_LEVELS)
    level0 = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=background)
    levels: list[Image] = [np.asarray(level0, dtype=np.uint8)]
    for _ in range(n_levels):
        down = cv2.pyrDown(levels[-1], borderType=cv2.BORDER_REPLICATE)
        levels.append(np.asarray(down, dtype=np.uint8))
    # Padding shifts the texture: texel (u, v) of the unpadded image is (u + pad, v + pad).
    return (
        tuple(levels),
        ppm,
        float(origin[0]) - pad / ppm,
        float(origin[1]) - pad / ppm,
    )


@functools.lru_cache(maxsize=4)
def _rays(
    width: int, height: int, k_bytes: bytes, dist_bytes: bytes
) -> tuple[Float32Array, Float32Array]:
    """Undistorted normalised (x, y) of every pixel, (H, W, 2), and the vignetting radius^2."""
    k = np.frombuffer(k_bytes, dtype=np.float64).reshape(3, 3)
    dist = np.frombuffer(dist_bytes, dtype=np.float64)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    pixels = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    if dist.size and np.any(dist != 0):
        normalised = cv2.undistortPoints(pixels, k, dist, criteria=UNDISTORT_CRITERIA)
    else:
        normalised = cv2.undistortPoints(pixels, k, np.zeros(5))
    xy = np.ascontiguousarray(normalised.reshape(height, width, 2), dtype=np.float32)
    radius2 = ((u - k[0, 2]) ** 2 + (v - k[1, 2]) ** 2).astype(np.float32)
    radius2 /= max(float(radius2.max()), 1.0)
    xy.setflags(write=False)
    radius2.setflags(write=False)
    return xy, radius2


def camera_rays(camera: CameraModel) -> tuple[Float32Array, Float32Array]:
    """Undistorted normalised ray coordinates (x/z, y/z) of every pixel, each (H, W) float32.

    Cached per camera model (size, K, dist); the first call for a camera undistorts every
    pixel, later calls are free.
    """
    xy, _ = _rays(camera.width, camera.height, camera.K.tobytes(), camera.dist.tobytes())
    return np.ascontiguousarray(xy[:, :, 0]), np.ascontiguousarray(xy[:, :, 1])


@functools.lru_cache(maxsize=32)
def _extent(target: Target) -> tuple[float, float, float, float]:
    """The printed extent of a target (cached: drawing the layout is not free)."""
    return target_extent_m(target)


def _image_window(
    camera: CameraModel, camera_T_target: Pose, target: Target, margin_m: float
) -> tuple[int, int, int, int, bool] | None:
    """Pixel rows and columns (r0, r1, c0, c1) that can show the board, or None for none.

    Projects densely sampled edges of the board plus margin; when part of it lies behind the
    camera the whole image is returned. The flag is True when the whole board is in front of
    the camera (then no ray that meets the plane behind the camera can meet the board).
    """
    x0, y0, x1, y1 = _extent(target)
    pad = margin_m + 1e-3
    s = np.linspace(0.0, 1.0, WINDOW_EDGE_SAMPLES)
    xa, xb, ya, yb = x0 - pad, x1 + pad, y0 - pad, y1 + pad
    xs = np.concatenate(
        [xa + (xb - xa) * s, np.full_like(s, xb), xb - (xb - xa) * s, np.full_like(s, xa)]
    )
    ys = np.concatenate(
        [np.full_like(s, ya), ya + (yb - ya) * s, np.full_like(s, yb), yb - (yb - ya) * s]
    )
    points = camera_T_target.apply(np.column_stack([xs, ys, np.zeros_like(xs)]))
    if np.all(points[:, 2] <= 0.0):
        return None
    if np.any(points[:, 2] <= 1e-3):
        return 0, camera.height, 0, camera.width, False
    uv = camera.project(points)
    c0 = max(math.floor(float(uv[:, 0].min())) - WINDOW_PAD_PX, 0)
    c1 = min(math.ceil(float(uv[:, 0].max())) + WINDOW_PAD_PX + 1, camera.width)
    r0 = max(math.floor(float(uv[:, 1].min())) - WINDOW_PAD_PX, 0)
    r1 = min(math.ceil(float(uv[:, 1].max())) + WINDOW_PAD_PX + 1, camera.height)
    if c1 - c0 < 2 or r1 - r0 < 2:
        return None
    return r0, r1, c0, c1, True


def _texture_ppm(
    camera: CameraModel, camera_T_target: Pose, target: Target, margin_m: float
) -> float:
    """Texture resolution (a power of two, pixels per metre) for the closest board point.

    The texture is TEXTURE_OVERSAMPLING times finer than the image there (interpolating an
    area-coverage texture shifts edges by up to ~0.09 texel), capped at TEXTURE_MAX_SIDE_PX.
    """
    x0, y0, x1, y1 = _extent(target)
    corners = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
    centre = corners.mean(axis=0, keepdims=True)
    depth = camera_T_target.apply(np.vstack([corners, centre]))[:, 2]
    front = depth[depth > 0]
    z_min = float(front.min()) if front.size else 1.0
    needed = TEXTURE_OVERSAMPLING * max(camera.fx, camera.fy) / max(z_min, 1e-3)
    extent = max(x1 - x0, y1 - y0) + 2.0 * margin_m
    cap = TEXTURE_MAX_SIDE_PX / max(extent, 1e-3)
    ppm = 2.0 ** math.ceil(math.log2(max(needed, TEXTURE_MIN_PPM)))
    if ppm > cap:
        ppm = 2.0 ** math.floor(math.log2(cap))
    return float(ppm)


def render_target(
    target: Target,
    camera: CameraModel,
    camera_T_target: Pose,
    *,
    rng: np.random.Generator,
    noise: ImageNoise | None = None,
    margin_m: float = DEFAULT_MARGIN_M,
    background_level: int = DEFAULT_BACKGROUND_LEVEL,
) -> Image:
    """Render the target as `camera` sees it from `camera_T_target`.

    Args:
        target: Chessboard, ChArUco board or AprilGrid.
        camera: Intrinsics and distortion; the image has its size.
        camera_T_target: Pose of the target in the camera frame.
        rng: Source of sensor noise (unused when `noise` adds none).
        noise: Optics and sensor effects; None renders a sharp, noise-free image.
        margin_m: White border around the pattern, metres.
        background_level: Grey level outside the board and its margin (0..255).

    Returns:
        Grey image, shape (height, width), dtype uint8.

    Raises:
        InvalidInputError: If the margin or background level is out of range.
    """
    if not math.isfinite(margin_m) or margin_m < 0.0:
        msg = f"render: expected margin_m >= 0, got {margin_m!r}"
        raise InvalidInputError(msg)
    if not 0 <= int(background_level) <= 255:
        msg = f"render: expected background_level in 0..255, got {background_level!r}"
        raise InvalidInputError(msg)
    effects = noise if noise is not None else ImageNoise()
    background = int(background_level)
    ppm_wanted = _texture_ppm(camera, camera_T_target, target, margin_m)
    levels, ppm, origin_x, origin_y = _pyramid(target, ppm_wanted, float(margin_m), background)
    xy_all, radius2 = _rays(camera.width, camera.height, camera.K.tobytes(), camera.dist.tobytes())
    out = np.full(radius2.shape, float(background), np.float32)
    window = _image_window(camera, camera_T_target, target, margin_m)
    # Plane homography: lambda (x, y, 1) = [r1 r2 t] (X, Y, 1)  =>  (X, Y, 1) ~ H^-1 (x, y, 1),
    # then texture pixels (u, v, 1) = A (X, Y, 1).
    r = camera_T_target.rotation
    h = np.column_stack([r[:, 0], r[:, 1], camera_T_target.translation])
    if window is None or abs(float(np.linalg.det(h))) < 1e-15:
        # Nothing of the board in front of the camera, or the camera in its plane.
        return _finish(out, effects, radius2, rng)
    r0, r1, c0, c1, in_front = window
    to_texture = np.array(
        [[ppm, 0.0, -origin_x * ppm - 0.5], [0.0, ppm, -origin_y * ppm - 0.5], [0.0, 0.0, 1.0]]
    )
    hom = to_texture @ np.linalg.inv(h)
    rays = np.ascontiguousarray(xy_all[r0:r1, c0:c1])
    shape = rays.shape
    if in_front:
        maps = cv2.perspectiveTransform(rays.reshape(-1, 1, 2), hom).reshape(shape)
        valid = None
    else:
        w = hom[2, 0] * rays[:, :, 0] + hom[2, 1] * rays[:, :, 1] + hom[2, 2]
        valid = w > MIN_RAY_DEPTH
        maps = cv2.perspectiveTransform(rays.reshape(-1, 1, 2), hom).reshape(shape)
        maps[~valid] = _FAR
    maps = np.asarray(maps, dtype=np.float32).reshape(shape)
    level = _mip_level(maps, valid, len(levels) - 1)
    out[r0:r1, c0:c1] = _sample(levels, maps, level, valid, background)
    return _finish(out, effects, radius2, rng)


def _mip_level(maps: Float32Array, valid: Any, top: int) -> Float32Array:
    """Per-pixel pyramid level log2(texels per pixel), estimated on a coarse grid."""
    s = LEVEL_GRID_STEP_PX
    height, width = maps.shape[:2]
    grid = maps[::s, ::s].astype(np.float64)
    if grid.shape[0] < 2 or grid.shape[1] < 2:
        return np.zeros((height, width), np.float32)
    # Forward differences between grid points s pixels apart (last row/column extrapolated).
    dx = np.diff(grid, axis=1, append=2 * grid[:, -1:] - grid[:, -2:-1])
    dy = np.diff(grid, axis=0, append=2 * grid[-1:, :] - grid[-2:-1, :])
    foot = np.maximum(np.hypot(dx[..., 0], dx[..., 1]), np.hypot(dy[..., 0], dy[..., 1])) / s
    lv = np.log2(np.maximum(foot, 1e-6))
    if valid is not None:
        ok = valid[::s, ::s]
        ok = ok & np.roll(ok, -1, axis=0) & np.roll(ok, -1, axis=1)
        lv = np.where(ok, lv, float(top))
    lv = np.clip(lv, 0.0, float(top)).astype(np.float32)
    return np.asarray(cv2.resize(lv, (width, height), interpolation=cv2.INTER_LINEAR))


def _sample(
    levels: tuple[Image, ...],
    maps: Float32Array,
    level: Float32Array,
    valid: Any,
    background: int,
) -> Float32Array:
    """Trilinear texture lookup: bilinear on the two pyramid levels nearest `level`.

    At most MAX_BLEND_LEVELS consecutive levels are sampled (from the finest one a pixel
    needs); the level map is clamped to them, so the blend weights sum to one.
    """
    lo = math.floor(float(level.min()))
    hi = min(math.ceil(float(level.max())), len(levels) - 1, lo + MAX_BLEND_LEVELS - 1)
    if hi > lo:
        level = np.clip(level, float(lo), float(hi))
    out = np.zeros(level.shape, np.float32)
    for k in range(lo, hi + 1):
        sampled = cv2.remap(
            levels[k],
            maps * np.float32(0.5**k),
            None,
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=float(background),
        )
        if hi == lo:
            out = sampled.astype(np.float32)
            break
        weight = np.maximum(np.float32(0.0), np.float32(1.0) - np.abs(level - np.float32(k)))
        out += weight * sampled
    if valid is not None:
        out[~valid] = float(background)
    return out


def _finish(
    image: Float32Array, effects: ImageNoise, radius2: Float32Array, rng: np.random.Generator
) -> Image:
    """Apply exposure, vignetting, blur and sensor noise; quantise to uint8."""
    if effects.exposure != 1.0:
        image = image * np.float32(effects.exposure)
    if effects.vignetting > 0.0:
        image = image * (np.float32(1.0) - np.float32(effects.vignetting) * radius2)
    if effects.blur_sigma_px > 0.0:
        image = np.asarray(cv2.GaussianBlur(image, (0, 0), effects.blur_sigma_px), np.float32)
    if effects.shot_noise_gain > 0.0 or effects.read_noise_std > 0.0:
        variance = np.float32(effects.read_noise_std**2) + np.float32(
            effects.shot_noise_gain
        ) * np.maximum(image, np.float32(0.0))
        image = image + np.sqrt(variance) * rng.standard_normal(image.shape, dtype=np.float32)
    return np.asarray(np.clip(np.rint(image), 0, 255), dtype=np.uint8)


__all__ = [
    "DEFAULT_BACKGROUND_LEVEL",
    "DEFAULT_MARGIN_M",
    "camera_rays",
    "render_target",
]
