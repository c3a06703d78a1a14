"""Minimal PNG writing for BGR frames (no OpenCV in the Python venv)."""
import struct
import zlib

import numpy as np


def write_png(path, bgr, w=None, h=None):
    """Writes an HxWx3 BGR uint8 array (or raw BGR bytes with w, h) as an RGB PNG."""
    a = np.asarray(bgr, dtype=np.uint8) if w is None else np.frombuffer(bytes(bgr), dtype=np.uint8).reshape(h, w, 3)
    a = a[:, :, ::-1]
    h, w = a.shape[:2]
    rows = b"".join(b"\x00" + a[y].tobytes() for y in range(h))
    chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(rows, 6)) + chunk(b"IEND", b""))


def write_png_grey(path, grey):
    """Writes an HxW uint8 array as an 8-bit greyscale PNG (masks)."""
    a = np.asarray(grey, dtype=np.uint8)
    h, w = a.shape
    rows = b"".join(b"\x00" + a[y].tobytes() for y in range(h))
    chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(rows, 6)) + chunk(b"IEND", b""))
