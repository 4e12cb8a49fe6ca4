"""The minimal PNG codec, against pypng (bundled with pyglet) and a spec-literal filter encoder."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from rigkit.errors import InputError
from rigkit.png import decode_png, encode_png


def _pypng():
    from pyglet.extlibs import png  # pure-Python PNG codec; importing it opens no display

    return png


def _image(shape, seed=0):
    rng = np.random.default_rng(seed)
    smooth = np.cumsum(rng.integers(-3, 4, shape), axis=1) % 256  # some structure, some noise
    return smooth.astype(np.uint8)


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_round_trip_and_pypng_agrees(channels):
    img = _image((23, 37, channels), seed=channels)
    data = encode_png(img)
    np.testing.assert_array_equal(decode_png(data), img)
    w, h, rows, info = _pypng().Reader(bytes=data).read()
    assert (w, h, info["planes"], info["bitdepth"]) == (37, 23, channels, 8)
    np.testing.assert_array_equal(np.array([list(r) for r in rows], dtype=np.uint8).reshape(img.shape), img)


def test_two_dimensional_input_is_greyscale_and_output_is_deterministic():
    img = _image((9, 11))
    assert encode_png(img) == encode_png(img.copy())
    np.testing.assert_array_equal(decode_png(encode_png(img)), img[:, :, None])


def test_decodes_files_written_by_pypng():
    png = _pypng()
    img = _image((17, 19, 3), seed=7)
    import io

    buf = io.BytesIO()
    png.Writer(19, 17, greyscale=False, alpha=False, bitdepth=8).write(buf, img.reshape(17, -1).tolist())
    np.testing.assert_array_equal(decode_png(buf.getvalue()), img)


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    return a if pa <= pb and pa <= pc else (b if pb <= pc else c)


def _filtered_png(img: np.ndarray, kinds: list[int]) -> bytes:
    """A PNG whose row y uses filter kinds[y % len(kinds)], written straight from the spec."""
    h, w, c = img.shape
    rows = img.reshape(h, w * c).astype(int).tolist()
    out = bytearray()
    prev = [0] * (w * c)
    for y, row in enumerate(rows):
        kind = kinds[y % len(kinds)]
        out.append(kind)
        for i, x in enumerate(row):
            a = row[i - c] if i >= c else 0
            b = prev[i]
            cc = prev[i - c] if i >= c else 0
            pred = [0, a, b, (a + b) // 2, _paeth(a, b, cc)][kind]
            out.append((x - pred) % 256)
        prev = row

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    colour = {1: 0, 2: 4, 3: 2, 4: 6}[c]
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(bytes(out))) + chunk(b"IEND", b""))


@pytest.mark.parametrize("kinds", [[0], [1], [2], [3], [4], [0, 1, 2, 3, 4]])
@pytest.mark.parametrize("channels", [3, 4])
def test_decodes_every_filter_type(kinds, channels):
    img = _image((13, 10, channels), seed=len(kinds) + channels)
    np.testing.assert_array_equal(decode_png(_filtered_png(img, kinds)), img)


def test_palette_with_transparency():
    png = _pypng()
    import io

    palette = [(255, 0, 0, 255), (0, 255, 0, 128), (0, 0, 255, 0)]
    idx = np.array([[0, 1, 2], [2, 1, 0]])
    buf = io.BytesIO()
    png.Writer(3, 2, palette=palette, bitdepth=8).write(buf, idx.tolist())
    np.testing.assert_array_equal(decode_png(buf.getvalue()), np.array(palette, dtype=np.uint8)[idx])


def test_bad_input_is_refused():
    good = encode_png(_image((4, 4, 3)))
    with pytest.raises(InputError, match="signature"):
        decode_png(b"GIF89a" + good[6:])
    corrupt = bytearray(good)
    corrupt[40] ^= 0xFF
    with pytest.raises(InputError, match="CRC|corrupt"):
        decode_png(bytes(corrupt))
    with pytest.raises(InputError, match="truncated"):
        decode_png(good[:30])
    with pytest.raises(InputError, match="uint8"):
        encode_png(np.zeros((2, 2, 3), dtype=np.float32))
    with pytest.raises(InputError, match="shape"):
        encode_png(np.zeros((2, 2, 5), dtype=np.uint8))
    sixteen = bytearray(good)
    ihdr = struct.pack(">IIBBBBB", 4, 4, 16, 2, 0, 0, 0)
    sixteen[16:29] = ihdr
    sixteen[29:33] = struct.pack(">I", zlib.crc32(b"IHDR" + ihdr) & 0xFFFFFFFF)
    with pytest.raises(InputError, match="8-bit"):
        decode_png(bytes(sixteen))
