"""Texture and screenshot images through Pillow: PNG and JPEG in, PNG out.

- :func:`decode_image` — PNG (any bit depth, palette, grey, alpha, 16-bit, interlaced) or
  JPEG (baseline, progressive, grey, CMYK) bytes → ``(H, W, 4)`` uint8 RGBA.
- :func:`encode_png` — a uint8 grey, grey+alpha, RGB or RGBA array → PNG bytes.
- :func:`image_size` — ``(width, height)`` from the header alone, without decoding pixels.
- :func:`encode_image` — a uint8 RGB array → PNG or JPEG bytes chosen by a file suffix
  (:func:`image_format` checks the suffix first, before any work).
- :func:`contact_sheet` — pictures of the same size tiled into one, each captioned.

Images come from files rigkit did not write (glTF textures), so they are treated as hostile:
the size an image declares is checked against :data:`MAX_IMAGE_PIXELS` before any pixel is
decoded, and every decoding failure becomes one :class:`~rigkit.errors.InputError` that
names the image.
"""

from __future__ import annotations

import io
import warnings
import zlib
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from rigkit.errors import InputError

if TYPE_CHECKING:
    from PIL import Image

__all__ = [
    "IMAGE_SUFFIXES",
    "MAX_IMAGE_PIXELS",
    "contact_sheet",
    "decode_image",
    "encode_image",
    "encode_png",
    "image_format",
    "image_size",
]

#: picture file suffixes rigkit writes, and their format
IMAGE_SUFFIXES = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG"}

#: Largest image (width × height) rigkit decodes: 64 Mpx, i.e. 256 MiB as RGBA — more than
#: any real texture (16384² is 256 Mpx only on exotic hardware) and little enough that a
#: tiny hostile file declaring a huge image cannot exhaust memory. Pillow's own
#: decompression-bomb limit is set to the same value.
MAX_IMAGE_PIXELS = 64 * 1024 * 1024

_FORMATS = ("PNG", "JPEG")
# What Pillow raises on damaged input: its plugins use SyntaxError for malformed headers,
# OSError for truncated or corrupt data, ValueError/struct errors for inconsistent chunks
# (and Image.DecompressionBombError, added by _pil).
_DECODE_ERRORS: tuple[type[BaseException], ...] = (
    OSError,
    SyntaxError,
    ValueError,
    EOFError,
    IndexError,
    TypeError,
    KeyError,
    zlib.error,
)


_PIL: list[ModuleType] = []  # Pillow's Image module, once imported


def _pil() -> ModuleType:
    """Pillow's ``Image`` module, imported on first use.

    A start-up that makes no picture skips Pillow; the first call sets its decompression-bomb
    limit to :data:`MAX_IMAGE_PIXELS`.
    """
    global _DECODE_ERRORS
    if not _PIL:
        from PIL import Image

        Image.MAX_IMAGE_PIXELS = MAX_IMAGE_PIXELS
        _DECODE_ERRORS = (*_DECODE_ERRORS, Image.DecompressionBombError)
        _PIL.append(Image)
    return _PIL[0]


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOI = b"\xff\xd8\xff"
_MODES = {1: "L", 2: "LA", 3: "RGB", 4: "RGBA"}


def _open(data: bytes, where: str) -> Image.Image:
    """The Pillow image of ``data`` with only its header read, size checked."""
    Image = _pil()
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise InputError(f"{where}: image data must be bytes, got {type(data).__name__}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # the size is checked below
            im = Image.open(io.BytesIO(bytes(data)), formats=_FORMATS)
    except Image.UnidentifiedImageError:
        head = bytes(data[:8])
        if head == _PNG_SIGNATURE or head[:3] == _JPEG_SOI:
            kind = "PNG" if head == _PNG_SIGNATURE else "JPEG"
            raise InputError(f"{where}: damaged {kind} header") from None
        raise InputError(f"{where}: not a PNG or JPEG image") from None
    except Image.DecompressionBombError as exc:  # Pillow's own check, at twice its limit
        raise InputError(f"{where}: image declares more than {MAX_IMAGE_PIXELS} pixels ({exc})") from None
    except _DECODE_ERRORS as exc:
        raise InputError(f"{where}: damaged image header ({exc})") from None
    w, h = im.size
    if w < 1 or h < 1 or w * h > MAX_IMAGE_PIXELS:
        raise InputError(f"{where}: image declares {w}×{h} pixels, more than {MAX_IMAGE_PIXELS} pixels or none")
    return im


def image_size(data: bytes, *, where: str = "image") -> tuple[int, int]:
    """Width and height an image declares, read from its header (no pixel is decoded).

    Parameters
    ----------
    data : bytes
        A PNG or JPEG file's bytes.
    where : str
        What the image is, for error messages (``"images[0]"``, a file name).

    Returns
    -------
    (int, int)
        ``(width, height)`` in pixels.

    Raises
    ------
    InputError
        When the header is damaged, the format is not PNG or JPEG, or the image is larger
        than :data:`MAX_IMAGE_PIXELS`.

    Examples
    --------
    >>> import numpy as np
    >>> image_size(encode_png(np.zeros((3, 5, 4), np.uint8)))
    (5, 3)
    """
    return _open(data, where).size


def _rgba(im: Image.Image, where: str) -> np.ndarray:
    """Decode the pixels of an opened image as (H, W, 4) uint8."""
    if im.mode == "P" and im.format == "PNG":
        # Pillow accepts a PLTE whose length is not a multiple of 3 and indexes past its
        # end (reading zeros); the PNG specification calls both errors.
        # A "P" image without a palette object counts as an empty PLTE (rejected below).
        palette = im.palette.palette if im.palette is not None else b""
        entries, rest = divmod(len(palette), 3)
        if rest or entries == 0:
            raise InputError(f"{where}: PNG palette has {len(palette)} bytes, not a multiple of 3")
        index = np.asarray(im)
        if index.size and int(index.max()) >= entries:
            raise InputError(f"{where}: PNG pixel uses palette entry {int(index.max())} of {entries}")
    if im.mode in ("I;16", "I;16B", "I;16L", "I"):
        # 16-bit grey: Pillow's conversion to 8 bits clips at 255 instead of scaling.
        grey = (np.asarray(im).astype(np.uint32) >> 8).astype(np.uint8)
        alpha = np.full(grey.shape, 255, np.uint8)
        trns = im.info.get("transparency")
        if isinstance(trns, int):
            alpha[np.asarray(im) == trns] = 0
        return np.stack([grey, grey, grey, alpha], axis=-1)
    return np.asarray(im.convert("RGBA"))


def decode_image(data: bytes, *, where: str) -> np.ndarray:
    """Decode a PNG or JPEG image into RGBA pixels.

    Parameters
    ----------
    data : bytes
        The image file's bytes. PNG of any bit depth and colour type (palette, grey, alpha,
        transparency chunk, 16-bit, interlaced) and JPEG (baseline, progressive, grey,
        CMYK) are decoded; 16-bit samples keep their high byte.
    where : str
        What the image is, for error messages (``"images[2]"``, a file name).

    Returns
    -------
    (H, W, 4) uint8 ndarray
        Row 0 is the top of the image; alpha is 255 where the image has none.

    Raises
    ------
    InputError
        A one-line message naming ``where`` when the image is damaged, truncated, not PNG
        or JPEG, or larger than :data:`MAX_IMAGE_PIXELS` (checked before decoding).

    Examples
    --------
    >>> import numpy as np
    >>> rgb = np.array([[[255, 0, 0], [0, 255, 0]]], np.uint8)
    >>> decode_image(encode_png(rgb), where="demo").tolist()
    [[[255, 0, 0, 255], [0, 255, 0, 255]]]
    """
    Image = _pil()
    im = _open(data, where)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            im.load()
            out = _rgba(im, where)
    except InputError:
        raise
    except (*_DECODE_ERRORS, Image.DecompressionBombWarning) as exc:
        raise InputError(f"{where}: damaged {im.format} image ({exc})") from None
    except MemoryError:  # within MAX_IMAGE_PIXELS, but more than this machine has free
        raise InputError(f"{where}: not enough memory to decode a {im.size[0]}×{im.size[1]} image") from None
    finally:
        im.close()
    return np.ascontiguousarray(out, dtype=np.uint8)


def encode_png(image: np.ndarray, *, level: int = 6) -> bytes:
    r"""Encode an 8-bit image as PNG (deterministic bytes for equal input).

    Parameters
    ----------
    image : (H, W), (H, W, 1), (H, W, 2), (H, W, 3) or (H, W, 4) uint8 ndarray
        Grey, grey+alpha, RGB or RGBA; row 0 at the top.
    level : int
        zlib compression level 0–9.

    Returns
    -------
    bytes
        The PNG file.

    Raises
    ------
    InputError
        When ``image`` is not uint8 or has another shape.

    Examples
    --------
    >>> import numpy as np
    >>> encode_png(np.zeros((2, 2, 3), np.uint8))[:8]
    b'\x89PNG\r\n\x1a\n'
    """
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise InputError(f"encode_png needs a uint8 image, got {a.dtype}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in _MODES or a.shape[0] < 1 or a.shape[1] < 1:
        raise InputError(f"encode_png needs an (H, W, 1|2|3|4) image, got shape {a.shape}")
    if not 0 <= level <= 9:
        raise InputError(f"encode_png level must be 0–9, got {level}")
    # Pillow infers L, LA, RGB or RGBA from the channel count.
    im = _pil().fromarray(np.ascontiguousarray(a[:, :, 0] if a.shape[2] == 1 else a))
    out = io.BytesIO()
    im.save(out, format="PNG", compress_level=level)
    return out.getvalue()


def image_format(path: str, *, what: str = "--out") -> str:
    """The picture format (``"PNG"`` or ``"JPEG"``) a file name asks for by its suffix.

    Raises
    ------
    InputError
        For any other suffix (named with ``what``).

    Examples
    --------
    >>> image_format("shot.PNG"), image_format("a/b.jpeg")
    ('PNG', 'JPEG')
    """
    import os

    suffix = os.path.splitext(str(path))[1].lower()
    if suffix not in IMAGE_SUFFIXES:
        raise InputError(f"{what} {path}: unknown picture type {suffix or '(none)'!r}; use .png, .jpg or .jpeg")
    return IMAGE_SUFFIXES[suffix]


def encode_image(image: np.ndarray, path: str, *, quality: int = 92) -> bytes:
    r"""Encode an (H, W, 3) uint8 RGB image in the format ``path``'s suffix names (PNG or JPEG).

    Examples
    --------
    >>> import numpy as np
    >>> encode_image(np.zeros((2, 2, 3), np.uint8), "x.jpg")[:3]
    b'\xff\xd8\xff'
    """
    fmt = image_format(path)
    if fmt == "PNG":
        return encode_png(image)
    a = np.asarray(image)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise InputError(f"encode_image: JPEG needs an (H, W, 3) uint8 image, got {a.dtype} {a.shape}")
    out = io.BytesIO()
    _pil().fromarray(np.ascontiguousarray(a)).save(out, format="JPEG", quality=quality)
    return out.getvalue()


def contact_sheet(
    images: list[np.ndarray], captions: list[str] | None = None, *, columns: int | None = None
) -> np.ndarray:
    """Tile equal-sized (H, W, 3) uint8 pictures row by row into one, captioned in a corner.

    Examples
    --------
    >>> import numpy as np
    >>> tiles = [np.full((4, 6, 3), v, np.uint8) for v in (0, 100, 200)]
    >>> contact_sheet(tiles, columns=2).shape
    (8, 12, 3)
    """
    if not images:
        raise InputError("contact_sheet: no pictures")
    h, w = images[0].shape[:2]
    if any(im.shape != images[0].shape for im in images):
        raise InputError("contact_sheet: the pictures differ in size")
    n = len(images)
    cols = columns if columns is not None else int(np.ceil(np.sqrt(n * h / w)))
    cols = max(1, min(cols, n))
    rows = -(-n // cols)
    sheet = np.full((rows * h, cols * w, 3), 48, np.uint8)  # empty tiles: dark grey, not a picture
    for i, im in enumerate(images):
        r, c = divmod(i, cols)
        sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = im[..., :3]
    if captions:
        from PIL import ImageDraw

        pil = _pil().fromarray(sheet)
        draw = ImageDraw.Draw(pil)
        for i, text in enumerate(captions[:n]):
            r, c = divmod(i, cols)
            x, y = c * w + 4, r * h + 3
            draw.rectangle([x - 2, y - 1, x + 7 * len(text) + 2, y + 12], fill=(20, 22, 26))
            draw.text((x, y), text, fill=(240, 240, 240))
        sheet = np.asarray(pil)
    return sheet
