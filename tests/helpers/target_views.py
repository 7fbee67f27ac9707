"""Camera-like views of rendered targets with exact ground truth (test helper).

A view is the texture warped by a homography onto a 4x supersampled canvas (bilinear) and
box-averaged down (INTER_AREA), which behaves like a sharp camera with area pixels. The
truth is the same homography applied to the texture coordinates of the object points.
"""

from __future__ import annotations

import cv2
import numpy as np

from handeye.targets import Target, TargetTexture, render_texture

SUPERSAMPLE = 4


def texture(target: Target, *, pixels_per_m: float, margin_m: float = 0.03) -> TargetTexture:
    return render_texture(target, pixels_per_m=pixels_per_m, margin_m=margin_m)


def homography_to_quad(tex: TargetTexture, quad: list[list[float]]) -> np.ndarray:
    """Homography (texture pixel -> view pixel) mapping the texture's outer corners to quad."""
    w, h = tex.width_px, tex.height_px
    src = np.float32([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    return cv2.getPerspectiveTransform(src, np.float32(quad))


def warped_view(
    tex: TargetTexture, homography: np.ndarray, size: tuple[int, int], *, blur_px: float = 0.0
) -> np.ndarray:
    w, h = size
    s = float(SUPERSAMPLE)
    up = np.array([[s, 0.0, (s - 1) / 2], [0.0, s, (s - 1) / 2], [0.0, 0.0, 1.0]])
    big = cv2.warpPerspective(
        tex.image,
        up @ homography,
        (w * SUPERSAMPLE, h * SUPERSAMPLE),
        flags=cv2.INTER_LINEAR,
        borderValue=255,
    )
    image = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
    if blur_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), blur_px)
    return image


def truth_pixels(
    tex: TargetTexture, homography: np.ndarray, object_points: np.ndarray
) -> np.ndarray:
    uv = tex.pixels_from_points(object_points).reshape(-1, 1, 2)
    return cv2.perspectiveTransform(uv, homography).reshape(-1, 2)


def rms_px(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((np.asarray(a) - np.asarray(b)) ** 2, axis=1))))
