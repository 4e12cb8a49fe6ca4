"""Write a glTF document (JSON + one binary buffer) as ``.glb`` or ``.gltf`` + ``.bin``, atomically."""

from __future__ import annotations

import os
import struct
from contextlib import ExitStack
from pathlib import Path
from urllib.parse import quote

import pygltflib

from rigkit.atomic import atomic_write
from rigkit.errors import ExportError
from rigkit.gltf.accessors import BufferBuilder

GENERATOR = "rigkit"


def _document_json(gltf: pygltflib.GLTF2) -> bytes:
    return gltf.gltf_to_json(separators=(",", ":"), indent=None).encode("utf-8")


def write_gltf(path: str | os.PathLike, gltf: pygltflib.GLTF2, buffer: BufferBuilder) -> int:
    """Write ``gltf`` with ``buffer`` as its only buffer; returns the bytes written.

    ``.glb``: one file (JSON chunk + BIN chunk). ``.gltf``: the JSON plus ``<stem>.bin``
    beside it. Both files are written through :func:`rigkit.atomic.atomic_write`, so a
    failure leaves no partial file and keeps whatever was there before.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".glb", ".gltf"):
        raise ExportError("the output file must end in .glb or .gltf", path)
    if not p.parent.is_dir() and str(p.parent):
        raise ExportError(f"folder {p.parent} does not exist", path)
    blob_len = buffer.length + (-buffer.length % 4)
    gltf.asset = pygltflib.Asset(generator=GENERATOR, version="2.0")
    gltf.accessors = [pygltflib.Accessor(**_sparse(a)) for a in buffer.accessors]
    gltf.bufferViews = [pygltflib.BufferView(**v) for v in buffer.views]
    if suffix == ".glb":
        gltf.buffers = [pygltflib.Buffer(byteLength=blob_len)] if blob_len else []
        js = _document_json(gltf)
        js += b" " * (-len(js) % 4)
        total = 12 + 8 + len(js) + ((8 + blob_len) if blob_len else 0)
        with atomic_write(p) as fh:
            fh.write(struct.pack("<4sII", b"glTF", 2, total))
            fh.write(struct.pack("<II", len(js), 0x4E4F534A))
            fh.write(js)
            if blob_len:
                fh.write(struct.pack("<II", blob_len, 0x004E4942))
                _write_chunks(fh, buffer)
        return total
    bin_path = p.with_suffix(".bin")
    gltf.buffers = [pygltflib.Buffer(uri=quote(bin_path.name), byteLength=blob_len)] if blob_len else []
    js = _document_json(gltf)
    with ExitStack() as stack:
        fj = stack.enter_context(atomic_write(p))
        if blob_len:
            fb = stack.enter_context(atomic_write(bin_path))
            _write_chunks(fb, buffer)
        fj.write(js)
    return len(js) + blob_len


def _write_chunks(fh, buffer: BufferBuilder) -> None:
    for c in buffer.chunks:
        fh.write(c)
    fh.write(b"\0" * (-buffer.length % 4))


def _sparse(acc: dict) -> dict:
    acc = dict(acc)
    if "bufferView" not in acc:
        acc["byteOffset"] = None  # pygltflib writes 0 by default, which needs a bufferView
    s = acc.get("sparse")
    if s is not None:
        acc["sparse"] = pygltflib.Sparse(
            count=s["count"],
            indices=pygltflib.AccessorSparseIndices(**s["indices"]),
            values=pygltflib.AccessorSparseValues(**s["values"]))
    return acc
