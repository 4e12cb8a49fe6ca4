"""A minimal PNG codec (zlib + struct): 8-bit, non-interlaced images to and from numpy.

- :func:`encode_png` — an ``(H, W)``, ``(H, W, 3)`` or ``(H, W, 4)`` uint8 array → PNG bytes.
  Every row uses the "Up" filter (a vectorised difference with the row above), which
  compresses smooth textures and screenshots well; the output is deterministic.
- :func:`decode_png` — PNG bytes → ``(H, W, C)`` uint8 array, for 8-bit greyscale,
  greyscale+alpha, RGB, RGBA and palette images, any of the five row filters.

Reference: the PNG specification (W3C, 2nd edition), chunks IHDR/PLTE/tRNS/IDAT/IEND.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from rigkit.errors import InputError

__all__ = ["encode_png", "decode_png"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}  # colour type -> samples per pixel
_COLOUR_TYPE = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> colour type


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode_png(image: np.ndarray, *, level: int = 6) -> bytes:
    """Encode an 8-bit image as PNG.

    Parameters
    ----------
    image : (H, W), (H, W, 1), (H, W, 2), (H, W, 3) or (H, W, 4) uint8 — grey, grey+alpha,
        RGB or RGBA, row 0 at the top
    level : zlib compression level 0–9
    """
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise InputError(f"encode_png needs a uint8 image, got {a.dtype}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in _COLOUR_TYPE or a.shape[0] < 1 or a.shape[1] < 1:
        raise InputError(f"encode_png needs an (H, W, 1|2|3|4) image, got shape {a.shape}")
    h, w, c = a.shape
    rows = a.reshape(h, w * c)
    up = rows.copy()
    up[1:] -= rows[:-1]  # uint8 wrap-around is the filter's modulo-256 arithmetic
    raw = np.empty((h, w * c + 1), dtype=np.uint8)
    raw[:, 0] = 2  # filter type Up (the first row's "above" is zero, so it is raw bytes)
    raw[:, 1:] = up
    ihdr = struct.pack(">IIBBBBB", w, h, 8, _COLOUR_TYPE[c], 0, 0, 0)
    return (_SIGNATURE + _chunk(b"IHDR", ihdr)
            + _chunk(b"IDAT", zlib.compress(raw.tobytes(), level)) + _chunk(b"IEND", b""))


def _unfilter(data: np.ndarray, h: int, stride: int, bpp: int) -> np.ndarray:
    """Undo the per-row filters (None, Sub, Up, Average, Paeth) of a decompressed stream."""
    rows = data.reshape(h, stride + 1)
    out = np.zeros((h, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.uint8)
    for y in range(h):
        kind = int(rows[y, 0])
        line = rows[y, 1:]
        if kind == 0:
            cur = line.copy()
        elif kind == 1:  # Sub: a running sum per byte lane, modulo 256
            lanes = np.zeros((-(-stride // bpp)) * bpp, dtype=np.int64)
            lanes[:stride] = line
            cur = (np.cumsum(lanes.reshape(-1, bpp), axis=0) % 256).astype(np.uint8).ravel()[:stride]
        elif kind == 2:
            cur = line + prev
        elif kind in (3, 4):
            cur = _unfilter_sequential(line, prev, bpp, kind)
        else:
            raise InputError(f"PNG row {y} has unknown filter type {kind}")
        out[y] = cur
        prev = cur
    return out


def _unfilter_sequential(line: np.ndarray, prev: np.ndarray, bpp: int, kind: int) -> np.ndarray:
    """Average (3) and Paeth (4) depend on the reconstructed byte to the left: one pass per row."""
    cur = bytearray(line.tobytes())
    up = prev.tobytes()
    n = len(cur)
    for i in range(n):
        left = cur[i - bpp] if i >= bpp else 0
        b = up[i]
        if kind == 3:
            pred = (left + b) >> 1
        else:
            ul = up[i - bpp] if i >= bpp else 0
            p = left + b - ul
            pa, pb, pc = abs(p - left), abs(p - b), abs(p - ul)
            pred = left if pa <= pb and pa <= pc else (b if pb <= pc else ul)
        cur[i] = (cur[i] + pred) & 0xFF
    return np.frombuffer(bytes(cur), dtype=np.uint8)


def decode_png(data: bytes) -> np.ndarray:
    """Decode an 8-bit non-interlaced PNG into an ``(H, W, C)`` uint8 array.

    C is 1 (grey), 2 (grey+alpha), 3 (RGB) or 4 (RGBA); palette images expand to RGB,
    or RGBA when they carry a tRNS chunk. Raises :class:`InputError` for anything else
    (16-bit or sub-byte samples, interlacing, a corrupt chunk).
    """
    data = bytes(data)
    if not data.startswith(_SIGNATURE):
        raise InputError("not a PNG file (bad signature)")
    pos = len(_SIGNATURE)
    header = None
    palette = trns = None
    idat = []
    while True:
        if pos + 8 > len(data):
            raise InputError("PNG file is truncated (no IEND chunk)")
        (length,), kind = struct.unpack(">I", data[pos:pos + 4]), data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        crc = data[pos + 8 + length:pos + 12 + length]
        if len(body) != length or len(crc) != 4:
            raise InputError(f"PNG chunk {kind!r} is truncated")
        if struct.unpack(">I", crc)[0] != zlib.crc32(kind + body) & 0xFFFFFFFF:
            raise InputError(f"PNG chunk {kind!r} has a bad CRC")
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"PLTE":
            palette = np.frombuffer(body, dtype=np.uint8).reshape(-1, 3)
        elif kind == b"tRNS":
            trns = np.frombuffer(body, dtype=np.uint8)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if header is None:
        raise InputError("PNG file has no IHDR chunk")
    w, h, depth, colour, _compression, _filter, interlace = header
    if depth != 8 or colour not in _CHANNELS:
        raise InputError(f"PNG with bit depth {depth} and colour type {colour} is not supported (8-bit only)")
    if interlace:
        raise InputError("interlaced PNG is not supported")
    c = _CHANNELS[colour]
    try:
        raw = np.frombuffer(zlib.decompress(b"".join(idat)), dtype=np.uint8)
    except zlib.error as exc:
        raise InputError(f"PNG image data is corrupt: {exc}") from None
    if raw.size != h * (w * c + 1):
        raise InputError(f"PNG image data has {raw.size} bytes, expected {h * (w * c + 1)}")
    img = _unfilter(raw, h, w * c, c).reshape(h, w, c)
    if colour == 3:
        if palette is None:
            raise InputError("palette PNG has no PLTE chunk")
        index = img[:, :, 0]
        if index.max(initial=0) >= len(palette):
            raise InputError("palette PNG indexes past its palette")
        if trns is not None:
            alpha = np.full(len(palette), 255, dtype=np.uint8)
            alpha[:len(trns)] = trns[:len(palette)]
            return np.concatenate([palette[index], alpha[index][:, :, None]], axis=2)
        return palette[index]
    return img
