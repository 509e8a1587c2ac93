"""Cameras and recording: render frames with PyBullet's CPU renderer, write MP4 with OpenCV.

Simulated executions are seen from three cameras, as in the paper: ``top``
(cenital) and two opposing elevated side views, ``side_a`` (from the south
wall) and ``side_b`` (from the north wall). The ``shifted`` domain has one
camera, ``corner``, with another pose and field of view, and a sensor model
(noise, blur, JPEG compression, colour cast) applied to each frame.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from timid.io import atomic_path
from timid.sim.bullet import pybullet
from timid.sim.world import World
from timid.videoio import iter_frames, open_video

SIM_VIEWS = ("top", "side_a", "side_b")
SHIFTED_VIEWS = ("corner",)
FOURCC = "mp4v"


@dataclass(frozen=True)
class Camera:
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float  # vertical field of view, degrees


CAMERAS: dict[str, Camera] = {
    "top": Camera(eye=(0, 0, 4.6), target=(0, 0, 0), up=(0, 1, 0), fov=42),
    "side_a": Camera(eye=(0, -3.3, 2.5), target=(0, -0.05, 0), up=(0, 0, 1), fov=46),
    "side_b": Camera(eye=(0, 3.3, 2.5), target=(0, 0.05, 0), up=(0, 0, 1), fov=46),
    "corner": Camera(eye=(2.2, -2.2, 2.8), target=(-0.15, 0.15, 0), up=(0, 0, 1), fov=64),
}


@dataclass(frozen=True)
class Sensor:
    """Per-frame degradation of a camera: the shifted domain's stand-in for a real sensor."""

    noise_std: float = 0.0  # Gaussian noise, in 0-255 units
    blur_sigma: float = 0.0  # Gaussian blur, pixels at 224 px (scaled with the image)
    jpeg_quality: int = 100  # 100: no compression step
    colour_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)  # RGB white-balance cast

    def apply(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = rgb.astype(np.float32) * np.asarray(self.colour_gain, dtype=np.float32)
        if self.blur_sigma > 0:
            sigma = self.blur_sigma * rgb.shape[0] / 224
            out = cv2.GaussianBlur(out, (0, 0), sigmaX=sigma)
        if self.noise_std > 0:
            out = out + rng.normal(0.0, self.noise_std, size=out.shape).astype(np.float32)
        out = np.clip(out, 0, 255).astype(np.uint8)
        if self.jpeg_quality < 100:
            ok, buffer = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            out = cv2.imdecode(buffer, cv2.IMREAD_COLOR)[..., ::-1]
        return np.ascontiguousarray(out)


CLEAN = Sensor()
SHIFTED_SENSOR = Sensor(noise_std=5.0, blur_sigma=0.7, jpeg_quality=40, colour_gain=(1.06, 1.0, 0.9))


class Renderer:
    """Renders one world from named cameras at a square image size.

    ``world`` is a :class:`World` or any scene with its ``client`` and
    ``appearance``; ``near`` and ``far`` bound what the cameras see, in metres.
    """

    def __init__(self, world: World, image_size: int, cameras: dict[str, Camera] = CAMERAS,
                 near: float = 0.1, far: float = 12.0):
        self.world = world
        self.size = image_size
        c = world.client
        self._matrices = {
            name: (c.computeViewMatrix(cam.eye, cam.target, cam.up),
                   c.computeProjectionMatrixFOV(cam.fov, 1.0, near, far))
            for name, cam in cameras.items()
        }

    def project(self, view: str, points) -> np.ndarray:
        """Pixel (column, row) of arena points (n, 3) in camera ``view``'s image."""
        view_matrix, projection = self._matrices[view]
        matrix = np.asarray(projection).reshape(4, 4).T @ np.asarray(view_matrix).reshape(4, 4).T
        points = np.atleast_2d(np.asarray(points, dtype=float))
        clip = np.c_[points, np.ones(len(points))] @ matrix.T
        ndc = clip[:, :2] / clip[:, 3:]
        return np.c_[(ndc[:, 0] + 1) / 2 * self.size, (1 - ndc[:, 1]) / 2 * self.size]

    def render(self, view: str) -> np.ndarray:
        """One RGB frame (size, size, 3) uint8 from camera ``view``."""
        view_matrix, projection = self._matrices[view]
        look = self.world.appearance
        _, _, rgba, _, _ = self.world.client.getCameraImage(
            self.size, self.size, view_matrix, projection,
            renderer=pybullet.ER_TINY_RENDERER, flags=pybullet.ER_NO_SEGMENTATION_MASK,
            shadow=0, lightDirection=look.light_direction,
            lightAmbientCoeff=look.ambient, lightDiffuseCoeff=look.diffuse, lightSpecularCoeff=0.05,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(self.size, self.size, 4)[..., :3]


def check_video(path: str | os.PathLike, n_frames: int, size: tuple[int, int]) -> None:
    """Raise OSError unless the video has ``n_frames`` frames of ``size`` (h, w) and its first and last decode."""
    capture = open_video(path)
    try:
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        if count != n_frames:
            raise OSError(f"{path}: the written video holds {count} frames, expected {n_frames}")
        for index in (0, n_frames - 1):
            capture.set(cv2.CAP_PROP_POS_FRAMES, index)
            ok, frame = capture.read()
            if not ok:
                raise OSError(f"{path}: frame {index} of the written video does not decode")
            if frame.shape[:2] != tuple(size):
                raise OSError(f"{path}: the written video is {frame.shape[1]}x{frame.shape[0]}, "
                              f"expected {size[1]}x{size[0]}")
    finally:
        capture.release()


def write_video(path: str | os.PathLike, frames: list[np.ndarray] | np.ndarray, fps: int) -> None:
    """Write RGB frames to an MP4 atomically, read back (frame count, first and last frame, size) first."""
    path = Path(path)
    frames = list(frames)
    if not frames:
        raise ValueError(f"{path}: no frames to write")
    height, width = frames[0].shape[:2]
    with atomic_path(path) as tmp:
        staging = tmp.with_name(tmp.name + ".mp4")  # OpenCV picks the container from the suffix
        try:
            writer = cv2.VideoWriter(str(staging), cv2.VideoWriter_fourcc(*FOURCC), fps, (width, height))
            if not writer.isOpened():
                raise OSError(f"{path}: OpenCV cannot open an MP4 writer ({FOURCC})")
            for frame in frames:
                writer.write(np.ascontiguousarray(frame[..., ::-1]))
            writer.release()
            check_video(staging, len(frames), (height, width))
            os.replace(staging, tmp)
        finally:
            staging.unlink(missing_ok=True)


def read_video(path: str | os.PathLike) -> np.ndarray:
    """All frames of a video as RGB (n, h, w, 3) uint8."""
    capture = open_video(path)
    try:
        frames = [frame[..., ::-1] for frame in iter_frames(capture)]
    finally:
        capture.release()
    return np.stack(frames) if frames else np.zeros((0, 0, 0, 3), np.uint8)
