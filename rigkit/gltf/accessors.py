"""glTF accessors: decode typed arrays out of buffers, and encode arrays into a binary buffer.

Decoding follows glTF 2.0 §3.6 (accessors, buffer views, byte strides, normalized
integers, sparse substitution, matrix column padding). Every declared size is checked
against the bytes actually present *before* an array is allocated, so a small file
cannot make the reader allocate gigabytes. pygltflib keeps the JSON but decodes none of
this, hence this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from rigkit.errors import GLTFError

COMPONENT_DTYPES: dict[int, np.dtype] = {
    5120: np.dtype("<i1"),
    5121: np.dtype("<u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
DTYPE_COMPONENTS = {v: k for k, v in COMPONENT_DTYPES.items()}
TYPE_SHAPES: dict[str, tuple[int, ...]] = {
    "SCALAR": (),
    "VEC2": (2,),
    "VEC3": (3,),
    "VEC4": (4,),
    "MAT2": (2, 2),
    "MAT3": (3, 3),
    "MAT4": (4, 4),
}
# Divisors of glTF's normalized-integer decoding (spec §3.11 "Animations" / "Meshes"):
# signed values use max(c / (2^(b-1) - 1), -1), unsigned c / (2^b - 1).
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}

# Accessors without a buffer view are zero-filled (usually under a sparse substitution);
# they are not backed by bytes, so their size is capped relative to the file instead.
ZERO_ACCESSOR_BYTES_PER_FILE_BYTE = 64
ZERO_ACCESSOR_MIN_BYTES = 1 << 20


def _int(obj: dict, key: str, where: str, path: str | None, *, default: object = None, minimum: int = 0) -> int:
    value = obj.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise GLTFError(f"{where}.{key} must be an integer, got {value!r}", path)
    if value < minimum:
        raise GLTFError(f"{where}.{key} = {value} is below {minimum}", path)
    return value


def _item(doc: dict, kind: str, index: object, where: str, path: str | None) -> dict:
    items = doc.get(kind)
    if (
        isinstance(index, bool)
        or not isinstance(index, int)
        or not isinstance(items, list)
        or not 0 <= index < len(items)
    ):
        n = len(items) if isinstance(items, list) else 0
        raise GLTFError(f"{where} refers to {kind}[{index!r}] but the file has {n}", path)
    item = items[index]
    if not isinstance(item, dict):
        raise GLTFError(f"{kind}[{index}] is not a JSON object", path)
    return item


def _view_bytes(
    doc: dict, buffers: Sequence[bytes], index: object, where: str, path: str | None
) -> tuple[memoryview, int | None]:
    """The bytes of a buffer view (bounds checked) and its byteStride (None if absent)."""
    bv = _item(doc, "bufferViews", index, where, path)
    w = f"bufferViews[{index}]"
    b = _int(bv, "buffer", w, path)
    if b >= len(buffers):
        raise GLTFError(f"{w}.buffer = {b} but the file has {len(buffers)} buffers", path)
    offset = _int(bv, "byteOffset", w, path, default=0)
    length = _int(bv, "byteLength", w, path, minimum=1)
    data = buffers[b]
    if offset + length > len(data):
        raise GLTFError(
            f"{w} (bytes {offset}..{offset + length}) runs past the end of buffers[{b}] ({len(data)} bytes)", path
        )
    stride = bv.get("byteStride")
    if stride is not None:
        stride = _int(bv, "byteStride", w, path, minimum=4)
        if stride > 252:
            raise GLTFError(f"{w}.byteStride = {stride} exceeds 252", path)
    return memoryview(data)[offset : offset + length], stride


def _strided(
    view: memoryview,
    offset: int,
    count: int,
    stride: int | None,
    dtype: np.dtype,
    shape: tuple[int, ...],
    where: str,
    path: str | None,
) -> np.ndarray:
    """(count, *shape) array of ``dtype`` read from ``view`` (checked to fit before reading)."""
    csize = dtype.itemsize
    if (shape == (2, 2) and csize == 1) or (shape == (3, 3) and csize in (1, 2)):
        col_stride = (shape[0] * csize + 3) // 4 * 4  # matrix columns start on 4-byte boundaries
    else:
        col_stride = (shape[0] if shape else 1) * csize
    ncols = shape[1] if len(shape) == 2 else 1
    esize = col_stride * (ncols - 1) + (shape[0] if shape else 1) * csize
    stride = esize if stride is None else stride
    if stride < esize:
        raise GLTFError(f"{where}: byteStride {stride} is smaller than the element size {esize}", path)
    need = offset + stride * (count - 1) + esize
    if need > len(view):
        raise GLTFError(
            f"{where}: {count} elements of {esize} bytes (stride {stride}) from offset {offset} "
            f"need {need} bytes but the buffer view has {len(view)}",
            path,
        )
    full: tuple[int, ...]
    strides: tuple[int, ...]
    if len(shape) == 2:
        full = (count, shape[1], shape[0])  # column-major storage
        strides = (stride, col_stride, csize)
    else:
        full = (count, *shape)
        strides = (stride, csize) if shape else (stride,)
    raw = np.ndarray(full, dtype=dtype, buffer=view, offset=offset, strides=strides)
    out = np.array(raw)  # copy: detaches from the file bytes and aligns
    return np.swapaxes(out, 1, 2) if len(shape) == 2 else out


def read_accessor(
    doc: dict,
    buffers: Sequence[bytes],
    index: object,
    path: str | None,
    *,
    where: str | None = None,
    file_bytes: int | None = None,
) -> np.ndarray:
    """Decode ``accessors[index]`` of a glTF JSON document.

    Parameters
    ----------
    doc : dict
        The glTF JSON.
    buffers : sequence of bytes
        Each buffer's bytes.
    index : object
        The JSON value naming the accessor (checked to be a valid index).
    path : str or None
        The file, for error messages; ``where`` names the referring field.
    file_bytes : int, optional
        The file's size, which caps accessors that no bytes back (all zeros, or sparse).

    Returns
    -------
    ndarray
        float64 for float and normalized accessors, int64 for the other integer accessors;
        shape ``(count,)``, ``(count, n)`` or ``(count, n, n)`` (matrices as numpy row-major
        ``M[row, col]``).

    Examples
    --------
    >>> b = BufferBuilder()
    >>> i = b.add_accessor(np.array([[1, 2, 3], [4, 5, 6]], np.float32))
    >>> doc = {"accessors": b.accessors, "bufferViews": b.views}
    >>> read_accessor(doc, [b.blob()], i, "x.glb").tolist()
    [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    """
    where = where or f"accessors[{index}]"
    acc = _item(doc, "accessors", index, where, path)
    w = f"accessors[{index}]"
    ctype = acc.get("componentType")
    if not isinstance(ctype, int) or isinstance(ctype, bool) or ctype not in COMPONENT_DTYPES:
        raise GLTFError(f"{w}.componentType {ctype!r} is not a glTF component type", path)
    dtype = COMPONENT_DTYPES[ctype]
    atype = acc.get("type")
    if not isinstance(atype, str) or atype not in TYPE_SHAPES:
        raise GLTFError(f"{w}.type {atype!r} is not a glTF accessor type", path)
    shape = TYPE_SHAPES[atype]
    count = _int(acc, "count", w, path, minimum=1)
    normalized = acc.get("normalized", False)
    if not isinstance(normalized, bool) or (normalized and ctype in (5125, 5126)):
        raise GLTFError(f"{w}.normalized = {normalized!r} is invalid for componentType {ctype}", path)
    ncomp = int(np.prod(shape)) if shape else 1

    if "bufferView" in acc:
        view, stride = _view_bytes(doc, buffers, acc["bufferView"], f"{w}.bufferView", path)
        offset = _int(acc, "byteOffset", w, path, default=0)
        out = _strided(view, offset, count, stride, dtype, shape, w, path)
    else:
        budget = max(ZERO_ACCESSOR_MIN_BYTES, ZERO_ACCESSOR_BYTES_PER_FILE_BYTE * (file_bytes or 0))
        if count * ncomp * dtype.itemsize > budget:
            raise GLTFError(
                f"{w} declares {count} zero-filled elements without a bufferView, more than this file's size allows",
                path,
            )
        out = np.zeros((count, *shape), dtype=dtype)

    sparse = acc.get("sparse")
    if sparse is not None:
        out = _apply_sparse(doc, buffers, sparse, out, dtype, shape, w, path)

    if normalized:
        res = out.astype(np.float64) / _NORM[ctype]
        if dtype.kind == "i":
            np.maximum(res, -1.0, out=res)
        return res
    if dtype.kind == "f":
        with np.errstate(invalid="ignore"):  # signalling NaNs in the bytes: refused just below, no warning
            res = out.astype(np.float64)
        if not np.all(np.isfinite(res)):
            raise GLTFError(f"{w} holds non-finite values", path)
        return res
    return out.astype(np.int64)


def _apply_sparse(
    doc: dict,
    buffers: Sequence[bytes],
    sparse: object,
    out: np.ndarray,
    dtype: np.dtype,
    shape: tuple[int, ...],
    w: str,
    path: str | None,
) -> np.ndarray:
    if not isinstance(sparse, dict):
        raise GLTFError(f"{w}.sparse is not a JSON object", path)
    ws = f"{w}.sparse"
    n = _int(sparse, "count", ws, path, minimum=1)
    if n > len(out):
        raise GLTFError(f"{ws}.count = {n} exceeds the accessor count {len(out)}", path)
    ind, val = sparse.get("indices"), sparse.get("values")
    if not isinstance(ind, dict) or not isinstance(val, dict):
        raise GLTFError(f"{ws} needs 'indices' and 'values' objects", path)
    ictype = ind.get("componentType")
    if ictype not in (5121, 5123, 5125) or isinstance(ictype, bool):
        raise GLTFError(f"{ws}.indices.componentType {ictype!r} must be an unsigned integer type", path)
    iview, _ = _view_bytes(doc, buffers, ind.get("bufferView"), f"{ws}.indices.bufferView", path)
    idx = _strided(
        iview,
        _int(ind, "byteOffset", f"{ws}.indices", path, default=0),
        n,
        None,
        COMPONENT_DTYPES[ictype],
        (),
        f"{ws}.indices",
        path,
    ).astype(np.int64)
    if np.any(idx >= len(out)) or np.any(np.diff(idx) <= 0):
        raise GLTFError(f"{ws}.indices must be strictly increasing and below {len(out)}", path)
    vview, _ = _view_bytes(doc, buffers, val.get("bufferView"), f"{ws}.values.bufferView", path)
    vals = _strided(
        vview, _int(val, "byteOffset", f"{ws}.values", path, default=0), n, None, dtype, shape, f"{ws}.values", path
    )
    out = out.copy() if not out.flags.writeable else out
    out[idx] = vals
    return out


# --- encoding ------------------------------------------------------------------------


class BufferBuilder:
    """Accumulates one binary buffer with its bufferViews and accessors (plain JSON dicts).

    Every view starts on a 4-byte boundary (the strictest glTF component alignment).

    Examples
    --------
    >>> b = BufferBuilder()
    >>> b.add_accessor(np.zeros((4, 3), np.float32), minmax=True)
    0
    >>> b.accessors[0]["type"], b.accessors[0]["max"], b.length
    ('VEC3', [0.0, 0.0, 0.0], 48)
    """

    def __init__(self) -> None:
        self.chunks: list[bytes | memoryview] = []
        self.length = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add_view(self, data: bytes | memoryview, *, target: int | None = None, stride: int | None = None) -> int:
        """Append ``data`` (4-byte aligned) as a new bufferView; its index.

        ``data`` is bytes or a flat byte view (kept without a copy until written).
        """
        pad = -self.length % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.length += pad
        view = {"buffer": 0, "byteOffset": self.length, "byteLength": len(data)}
        if stride is not None:
            view["byteStride"] = stride
        if target is not None:
            view["target"] = target
        self.chunks.append(data)
        self.length += len(data)
        self.views.append(view)
        return len(self.views) - 1

    def add_accessor(
        self,
        array: np.ndarray,
        *,
        view: int | None = None,
        byte_offset: int = 0,
        target: int | None = None,
        normalized: bool = False,
        minmax: bool = False,
        sparse: dict | None = None,
        count: int | None = None,
    ) -> int:
        """Store ``array`` (already in its final dtype: f4, u1, u2 or u4) as an accessor.

        With ``view`` given the bytes are already stored there (``byte_offset`` inside it);
        ``minmax`` records exact per-component bounds (required for POSITION and
        animation inputs; the validator checks them against the stored values).
        """
        a = np.ascontiguousarray(array)
        if a.dtype not in DTYPE_COMPONENTS:
            raise TypeError(f"cannot store dtype {a.dtype} in a glTF accessor")
        shape = a.shape[1:]
        atype = (
            next(k for k, v in TYPE_SHAPES.items() if v == shape and not k.startswith("MAT"))
            if len(shape) < 2
            else {(4, 4): "MAT4"}[shape]
        )
        if view is None and sparse is None:
            data = np.swapaxes(a, 1, 2).tobytes() if len(shape) == 2 else a.tobytes()
            view = self.add_view(data, target=target)
        acc: dict[str, Any] = {"componentType": DTYPE_COMPONENTS[a.dtype], "count": int(count or len(a)), "type": atype}
        if view is not None:
            acc["bufferView"] = view
            if byte_offset:
                acc["byteOffset"] = int(byte_offset)
        if normalized:
            acc["normalized"] = True
        if minmax and len(a):
            # per component along contiguous rows: a reduction down the columns of an (n, 3)
            # array is ~25x slower (strided), and morph targets need this for every frame
            cols = np.ascontiguousarray(a.reshape(len(a), -1).T)
            lo, hi = cols.min(axis=1), cols.max(axis=1)
            if sparse is not None and len(a) < acc["count"]:  # the implicit zeros count too
                lo, hi = np.minimum(lo, 0), np.maximum(hi, 0)
            acc["min"] = [_num(x) for x in lo]
            acc["max"] = [_num(x) for x in hi]
        if sparse:  # an empty dict: no data at all, the accessor is all zeros
            acc["sparse"] = sparse
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def blob(self) -> bytes:
        """The whole buffer, padded to a multiple of 4 bytes."""
        pad = -self.length % 4
        return b"".join(self.chunks) + b"\0" * pad


def _num(x: np.generic) -> float | int:
    # float32 values print exactly through float64 repr, which the validator compares against.
    return int(x) if np.issubdtype(type(x), np.integer) else float(x)


def quantize_weights(weights: np.ndarray, dtype: type[np.unsignedinteger] = np.uint16) -> np.ndarray:
    """Non-negative rows summing to one → normalized unsigned integers.

    Each row sums exactly to the type's maximum (largest-remainder rounding), as the
    validator requires.

    Examples
    --------
    >>> quantize_weights(np.array([[1 / 3, 1 / 3, 1 / 3, 0.0]]), np.uint8).tolist()
    [[85, 85, 85, 0]]
    """
    w = np.asarray(weights, dtype=np.float64)
    top = float(np.iinfo(dtype).max)
    scaled = w * top
    q = np.floor(scaled)
    short = (top - q.sum(axis=1)).round().astype(np.int64)  # units still to hand out per row
    frac = scaled - q
    order = np.argsort(-frac, axis=1, kind="stable")
    ranks = np.empty_like(order)
    np.put_along_axis(ranks, order, np.arange(w.shape[1])[None, :].repeat(len(w), 0), axis=1)
    q += ranks < short[:, None]
    return q.astype(dtype)
