"""sensor_msgs/Image for the ground station's views: read straight from the serialized message
(what rclpy's ``raw=True`` subscriptions and the stand-in's hand over), without turning 900 kB of
pixels into Python objects, and made into an RGB array the page can draw.

The generic decoder (``get_message("sensor_msgs/msg/Image").deserialize``) is the test oracle for
:func:`parse_image`; this one exists because the generic one builds a list of ints per frame:
68 ms per 640x480 rgb8 frame with the step to numpy, against 0.7 ms here, while the camera sends 30
frames a second (``scripts/bench_dashboard.py``, docs/results.md).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

#: Encodings the views convert (sensor_msgs/image_encodings names) to channels and the RGB order.
ENCODINGS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1, "8UC1": 1}


class ImageError(ValueError):
    """A serialized Image that cannot be read or shown, with what was wrong."""


@dataclass
class RawImage:
    stamp_s: float
    frame_id: str
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


def parse_image(raw: bytes) -> RawImage:
    """The fields of a serialized sensor_msgs/Image (encapsulation header + XCDR1 payload)."""
    if len(raw) < 4:
        raise ImageError(f"{len(raw)} bytes: shorter than the encapsulation header")
    if raw[0:2] not in (b"\x00\x01", b"\x00\x00"):
        raise ImageError(f"encapsulation {raw[0:2].hex()}: only CDR (00 00 big endian, 00 01 little endian) is read")
    end = "<" if raw[1] == 1 else ">"
    body = memoryview(raw)[4:]
    pos = 0

    def align(n: int) -> None:
        nonlocal pos
        pos += -pos % n

    def u32() -> int:
        nonlocal pos
        align(4)
        if pos + 4 > len(body):
            raise ImageError("truncated")
        (v,) = struct.unpack_from(end + "I", body, pos)
        pos += 4
        return v

    def string() -> str:
        nonlocal pos
        n = u32()
        if n == 0 or pos + n > len(body):
            raise ImageError("bad string length")
        s = bytes(body[pos:pos + n - 1]).decode("utf-8", "replace")
        pos += n
        return s

    sec = u32()
    sec = sec - (1 << 32) if sec >= 1 << 31 else sec
    nanosec = u32()
    frame_id = string()
    height, width = u32(), u32()
    encoding = string()
    if pos + 1 > len(body):
        raise ImageError("truncated")
    is_bigendian = body[pos]
    pos += 1
    step = u32()
    n = u32()
    if pos + n > len(body):
        raise ImageError(f"data says {n} bytes, {len(body) - pos} follow")
    return RawImage(sec + nanosec * 1e-9, frame_id, height, width, encoding, is_bigendian, step, body[pos:pos + n])


def to_rgb(img: RawImage, max_width: int) -> np.ndarray:
    """The image as uint8 [h, w, 3] RGB (mono as grey), every k-th pixel so that w <= max_width."""
    ch = ENCODINGS.get(img.encoding)
    if ch is None:
        raise ImageError(f"encoding {img.encoding!r} is not shown (shown: {', '.join(ENCODINGS)})")
    if img.width == 0 or img.height == 0:
        raise ImageError("empty image")
    if img.step < img.width * ch or len(img.data) < img.step * img.height:
        raise ImageError(f"{img.width}x{img.height} {img.encoding} needs step >= {img.width * ch} and "
                         f"{img.step * img.height} bytes; it has step {img.step} and {len(img.data)} bytes")
    k = max(1, -(-img.width // max_width))
    a = np.frombuffer(img.data, np.uint8, img.step * img.height).reshape(img.height, img.step)
    px = a[::k, :img.width * ch].reshape(-1, img.width, ch)[:, ::k]
    if ch == 1:
        return np.repeat(px, 3, axis=2)
    if img.encoding.startswith("bgr"):
        return np.ascontiguousarray(px[:, :, 2::-1])
    return np.ascontiguousarray(px[:, :, :3])


def mask_like(img: RawImage, shape: tuple[int, int]) -> np.ndarray:
    """A mono8 mask as uint8 [h, w] (0 or 1) resampled to ``shape`` (the shown frame's h, w)."""
    if img.encoding not in ("mono8", "8UC1"):
        raise ImageError(f"mask encoding {img.encoding!r}: a mask is mono8")
    if img.width == 0 or img.height == 0 or img.step < img.width or len(img.data) < img.step * img.height:
        raise ImageError(f"mask {img.width}x{img.height} step {img.step} with {len(img.data)} bytes")
    a = np.frombuffer(img.data, np.uint8, img.step * img.height).reshape(img.height, img.step)[:, :img.width]
    h, w = shape
    rows = (np.arange(h) * img.height) // h
    cols = (np.arange(w) * img.width) // w
    return (a[rows][:, cols] > 0).astype(np.uint8)
