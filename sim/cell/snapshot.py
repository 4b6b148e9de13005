"""Pictures of the simulated cell: PyBullet's TinyRenderer (CPU, works in DIRECT mode) and a
tiny PNG writer (zlib; no image library needed).

320 x 240 renders in ~30-60 ms without the segmentation mask (ecosystem notes section 6).
"""

from __future__ import annotations

import struct
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p
from numpy.typing import NDArray

UInt8Array = NDArray[np.uint8]


@dataclass(frozen=True)
class Camera:
    """Look-at camera: eye and target (world, m), vertical field of view (deg)."""

    eye: tuple[float, float, float] = (2.3, 0.45, 2.0)
    target: tuple[float, float, float] = (0.4, 0.0, 0.6)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov: float = 55.0


def render(client_id: int, width: int = 320, height: int = 240,
           camera: Camera | None = None) -> UInt8Array:
    """RGB image (height, width, 3) uint8 of the scene with the TinyRenderer."""
    cam = camera or Camera()
    view = p.computeViewMatrix(cam.eye, cam.target, cam.up, physicsClientId=client_id)
    proj = p.computeProjectionMatrixFOV(cam.fov, width / height, 0.05, 20.0,
                                        physicsClientId=client_id)
    img = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                           flags=p.ER_NO_SEGMENTATION_MASK, shadow=0,
                           lightDirection=[1.0, -0.6, 2.0], physicsClientId=client_id)
    rgba = np.asarray(img[2], dtype=np.uint8).reshape(height, width, 4)
    return np.ascontiguousarray(rgba[:, :, :3])


def png_bytes(rgb: UInt8Array) -> bytes:
    """PNG file contents of an RGB image (H, W, 3) uint8 (filter 0 rows, zlib level 6)."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6))
            + chunk(b"IEND", b""))


def write_png(client_id: int, path: str | Path, width: int = 320, height: int = 240,
              camera: Camera | None = None) -> dict[str, float]:
    """Render and write a PNG; returns ``{"render_ms", "write_ms", "bytes"}``."""
    t0 = time.perf_counter()
    rgb = render(client_id, width, height, camera)
    t1 = time.perf_counter()
    data = png_bytes(rgb)
    Path(path).write_bytes(data)
    t2 = time.perf_counter()
    return {"render_ms": 1000.0 * (t1 - t0), "write_ms": 1000.0 * (t2 - t1),
            "bytes": float(len(data))}
