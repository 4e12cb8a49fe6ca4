"""rigkit.images against images written by Pillow, pypng and by hand, and real glTF textures.

The expected pixels come from the arrays the files were made from (PNG is lossless), or
for JPEG from Pillow's own decoder and closeness to the source; hostile headers must be
refused with one-line InputErrors before any pixel is allocated.
"""

from __future__ import annotations

import io
import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from rigkit.errors import InputError
from rigkit.images import MAX_IMAGE_PIXELS, decode_image, encode_png, image_size
from support.gltf_build import shared_model

SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _pypng():
    from pyglet.extlibs import (
        png,  # pure-Python PNG codec: an encoder independent of Pillow
    )

    return png


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def _image(shape, seed=0, dtype=np.uint8):
    rng = np.random.default_rng(seed)
    top = np.iinfo(dtype).max
    smooth = np.cumsum(rng.integers(-(top // 60), top // 60 + 1, shape), axis=1) % (top + 1)
    return smooth.astype(dtype)


def _as_rgba(img: np.ndarray) -> np.ndarray:
    """Grey / grey+alpha / RGB / RGBA uint8 → RGBA, as the PNG specification expands them."""
    img = img[:, :, None] if img.ndim == 2 else img
    c = img.shape[2]
    rgb = np.repeat(img[:, :, :1], 3, axis=2) if c in (1, 2) else img[:, :, :3]
    alpha = img[:, :, -1:] if c in (2, 4) else np.full((*img.shape[:2], 1), 255, np.uint8)
    return np.concatenate([rgb, alpha], axis=2)


def _pillow_png(array: np.ndarray, **save) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(array).save(buf, format="PNG", **save)
    return buf.getvalue()


def _raises_one_line(data: bytes, match: str, where: str = "images[7]") -> InputError:
    with pytest.raises(InputError, match=match) as info:
        decode_image(data, where=where)
    msg = str(info.value)
    assert where in msg and "\n" not in msg
    return info.value


# --- PNG ------------------------------------------------------------------------------


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_png_round_trip_and_pypng_reads_what_we_write(channels):
    img = _image((23, 37, channels), seed=channels)
    data = encode_png(img)
    assert encode_png(img.copy()) == data  # deterministic
    np.testing.assert_array_equal(decode_image(data, where="t"), _as_rgba(img))
    w, h, rows, info = _pypng().Reader(bytes=data).read()
    assert (w, h, info["planes"], info["bitdepth"]) == (37, 23, channels, 8)
    np.testing.assert_array_equal(np.array([list(r) for r in rows], np.uint8).reshape(img.shape), img)


@pytest.mark.parametrize("bitdepth", [1, 2, 4])
@pytest.mark.parametrize("interlace", [False, True])
def test_sub_byte_grey_scales_to_full_range(bitdepth, interlace):
    levels = _image((11, 13), seed=bitdepth) % (1 << bitdepth)
    buf = io.BytesIO()
    _pypng().Writer(13, 11, greyscale=True, bitdepth=bitdepth, interlace=interlace).write(buf, levels.tolist())
    grey = (levels.astype(np.int64) * 255 // ((1 << bitdepth) - 1)).astype(np.uint8)  # PNG spec §13.12
    np.testing.assert_array_equal(decode_image(buf.getvalue(), where="t"), _as_rgba(grey))


@pytest.mark.parametrize("planes", [1, 2, 3, 4])
@pytest.mark.parametrize("interlace", [False, True])
def test_sixteen_bit_keeps_the_high_byte(planes, interlace):
    img = _image((9, 14, planes), seed=10 + planes, dtype=np.uint16)
    buf = io.BytesIO()
    _pypng().Writer(14, 9, greyscale=planes < 3, alpha=planes in (2, 4), bitdepth=16, interlace=interlace).write(
        buf, img.reshape(9, -1).tolist()
    )
    np.testing.assert_array_equal(decode_image(buf.getvalue(), where="t"), _as_rgba((img >> 8).astype(np.uint8)))


@pytest.mark.parametrize("bitdepth", [2, 4, 8])
def test_palette_with_transparency(bitdepth):
    palette = [(255, 0, 0, 255), (0, 255, 0, 128), (0, 0, 255, 0), (9, 8, 7, 6)]
    idx = _image((5, 7), seed=bitdepth) % 4
    buf = io.BytesIO()
    _pypng().Writer(7, 5, palette=palette, bitdepth=bitdepth).write(buf, idx.tolist())
    np.testing.assert_array_equal(decode_image(buf.getvalue(), where="t"), np.array(palette, np.uint8)[idx])


@pytest.mark.parametrize("mode", ["L", "RGB"])
def test_transparency_chunk_on_grey_and_rgb(mode):
    img = _image((8, 8, 3), seed=4)
    img[2, 3] = (10, 20, 30)
    if mode == "L":
        img = img[:, :, 0]
        key = int(img[2, 3])
    else:
        key = (10, 20, 30)
    out = decode_image(_pillow_png(img, transparency=key), where="t")
    keyed = (img == key) if mode == "L" else np.all(img == key, axis=2)
    np.testing.assert_array_equal(out[:, :, 3], np.where(keyed, 0, 255))
    np.testing.assert_array_equal(out[:, :, :3], _as_rgba(img)[:, :, :3])


def test_pillow_interlaced_and_optimized_pngs():
    img = _image((31, 17, 4), seed=3)
    for kw in ({"optimize": True}, {"compress_level": 0}, {"compress_level": 9}):
        np.testing.assert_array_equal(decode_image(_pillow_png(img, **kw), where="t"), img)


def _filtered_png(img: np.ndarray, kinds: list[int]) -> bytes:
    """A PNG whose row y uses filter kinds[y % len(kinds)], encoded literally from the spec."""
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
            ul = prev[i - c] if i >= c else 0
            p = a + b - ul
            paeth = (
                a
                if abs(p - a) <= abs(p - b) and abs(p - a) <= abs(p - ul)
                else (b if abs(p - b) <= abs(p - ul) else ul)
            )
            out.append((x - [0, a, b, (a + b) // 2, paeth][kind]) % 256)
        prev = row
    colour = {1: 0, 2: 4, 3: 2, 4: 6}[c]
    return (
        SIGNATURE
        + _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0))
        + _chunk(b"IDAT", zlib.compress(bytes(out)))
        + _chunk(b"IEND", b"")
    )


@pytest.mark.parametrize("kinds", [[0], [1], [2], [3], [4], [0, 1, 2, 3, 4]])
def test_every_filter_type(kinds):
    img = _image((13, 10, 4), seed=len(kinds))
    np.testing.assert_array_equal(decode_image(_filtered_png(img, kinds), where="t"), img)


# --- JPEG -----------------------------------------------------------------------------


def _jpeg(array: np.ndarray, mode: str | None = None, **save) -> bytes:
    im = Image.fromarray(array)
    if mode is not None:
        im = im.convert(mode)
    buf = io.BytesIO()
    im.save(buf, format="JPEG", quality=92, **save)
    return buf.getvalue()


@pytest.mark.parametrize("kind", ["baseline", "progressive", "grey", "cmyk"])
def test_jpeg_matches_pillow_and_the_source(kind):
    y, x = np.mgrid[0:48, 0:64]
    src = np.stack([x * 4, y * 5, (x + y) * 2], axis=2).astype(np.uint8)  # smooth: JPEG keeps it closely
    mode = {"grey": "L", "cmyk": "CMYK"}.get(kind)
    data = _jpeg(src, mode, progressive=kind == "progressive")
    out = decode_image(data, where="t")
    assert out.shape == (48, 64, 4) and np.all(out[:, :, 3] == 255)
    np.testing.assert_array_equal(out, np.asarray(Image.open(io.BytesIO(data)).convert("RGBA")))
    ref = src if mode is None else np.asarray(Image.fromarray(src).convert(mode).convert("RGB"))
    assert np.abs(out[:, :, :3].astype(int) - ref).mean() < 3.0


# --- real textures --------------------------------------------------------------------


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb"])
def test_textures_of_shared_models(name):
    pygltflib = pytest.importorskip("pygltflib")
    from rigkit.gltf import load_character

    path = shared_model(name)
    g = pygltflib.GLTF2().load(str(path))  # an independent reader for the image bytes
    blob = g.binary_blob()
    images = []
    for im in g.images:
        bv = g.bufferViews[im.bufferView]
        images.append(blob[bv.byteOffset or 0 : (bv.byteOffset or 0) + bv.byteLength])
    assert images
    for i, data in enumerate(images):
        out = decode_image(data, where=f"{name} images[{i}]")
        ref = np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))
        np.testing.assert_array_equal(out, ref)
        assert image_size(data) == (out.shape[1], out.shape[0])
    # the loader keeps the texture's bytes as they are (JPEG stays JPEG)
    mats = load_character(path).materials
    assert mats[0].base_color_texture in images
    assert mats[0].texture_mime == ("image/jpeg" if mats[0].base_color_texture[:2] == b"\xff\xd8" else "image/png")


# --- hostile and damaged input --------------------------------------------------------


def _png(w: int, h: int, colour: int = 2, idat: bytes = b"", extra: bytes = b"") -> bytes:
    return (
        SIGNATURE
        + _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0))
        + extra
        + _chunk(b"IDAT", idat or zlib.compress(b"\0" * 64))
        + _chunk(b"IEND", b"")
    )


def test_huge_declared_size_is_refused_before_decoding():
    data = _png(20000, 20000)
    assert len(data) < 200
    _raises_one_line(data, f"declares more than {MAX_IMAGE_PIXELS} pixels.*400000000")
    with pytest.raises(InputError, match="400000000"):
        image_size(data)
    # just inside the limit is not refused for its size (it fails later, on its missing rows)
    side = int(MAX_IMAGE_PIXELS**0.5)
    assert image_size(_png(side, side)) == (side, side)
    _raises_one_line(_png(side, side), "damaged")


def test_huge_jpeg_header_is_refused():
    data = bytearray(_jpeg(np.zeros((8, 8, 3), np.uint8)))
    sof = data.index(b"\xff\xc0")
    data[sof + 5 : sof + 9] = struct.pack(">HH", 60000, 60000)
    _raises_one_line(bytes(data), f"declares more than {MAX_IMAGE_PIXELS} pixels")
    data[sof + 5 : sof + 9] = struct.pack(">HH", 9000, 9000)  # between Pillow's limit and twice it
    _raises_one_line(bytes(data), "declares 9000×9000 pixels")


def test_damaged_pngs():
    good = encode_png(_image((16, 16, 3)))
    for cut in (20, 40, len(good) // 3, len(good) // 2):  # cut in the header or the pixel data
        _raises_one_line(good[:cut], "damaged|not a PNG")
    corrupt = bytearray(good)
    corrupt[40] ^= 0xFF
    _raises_one_line(bytes(corrupt), "damaged")
    short_ihdr = SIGNATURE + _chunk(b"IHDR", struct.pack(">II", 4, 4)) + _chunk(b"IEND", b"")
    _raises_one_line(short_ihdr, "damaged")
    rows = b"".join(b"\0" + bytes(4) for _ in range(4))
    plte4 = _png(4, 4, colour=3, idat=zlib.compress(rows), extra=_chunk(b"PLTE", b"\1\2\3\4"))
    _raises_one_line(plte4, "palette")
    past = _png(
        4,
        4,
        colour=3,
        idat=zlib.compress(b"".join(b"\0" + bytes([0, 1, 2, 3]) for _ in range(4))),
        extra=_chunk(b"PLTE", bytes(6)),
    )
    _raises_one_line(past, "palette entry 3 of 2")
    _raises_one_line(b"GIF89a" + good[6:], "not a PNG or JPEG")
    _raises_one_line(b"", "not a PNG or JPEG")


def test_truncated_jpeg():
    data = _jpeg(_image((32, 32, 3), seed=1))
    _raises_one_line(data[: len(data) // 2], "damaged")


def test_encode_refuses_bad_arrays():
    with pytest.raises(InputError, match="uint8"):
        encode_png(np.zeros((2, 2, 3), dtype=np.float32))
    with pytest.raises(InputError, match="shape"):
        encode_png(np.zeros((2, 2, 5), dtype=np.uint8))
    with pytest.raises(InputError, match="shape"):
        encode_png(np.zeros((0, 2, 3), dtype=np.uint8))
