"""The one home of the glTF container: ``.glb`` and ``.gltf`` (+ ``.bin``) read and written.

- :func:`read_document`: a file → :class:`Document` (the parsed, checked JSON as plain
  dicts and lists, and every buffer's bytes).
- :func:`write_gltf`: a JSON dict and one :class:`~rigkit.gltf.accessors.BufferBuilder` →
  a ``.glb``, or a ``.gltf`` with a ``.bin`` beside it, written atomically.

Why plain dicts for both directions, and not pygltflib: reading must treat every file as
hostile, so each field is checked where it is used (type, range, index bounds) and a bad
one raises :class:`~rigkit.errors.GLTFError` naming it; pygltflib's dataclasses accept any
JSON without such checks, so the loader would validate dicts either way. On the writing side
pygltflib only turned our dicts into objects and back into JSON (with workarounds for
defaults it writes, like ``byteOffset: 0`` on accessors without a view). One representation
also lets the viewer pose a document in memory (rewrite node values in the dict) and hand
it straight back to the loader, with no temporary file. pygltflib stays a test dependency:
an independent reader for round-trip tests.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, NoReturn
from urllib.parse import quote, unquote

import numpy as np

from rigkit.atomic import Transaction, current_transaction, transaction
from rigkit.errors import ExportError, GLTFError
from rigkit.gltf.accessors import BufferBuilder, read_accessor
from rigkit.gltf.uris import load_uri

__all__ = ["GENERATOR", "Document", "read_document", "unrelated_sidecar", "write_gltf"]

GENERATOR = "rigkit"
GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
# Extensions that only widen what accessors may hold, which the decoder handles anyway.
SUPPORTED_REQUIRED = frozenset({"KHR_mesh_quantization"})


@dataclass
class Document:
    """A parsed glTF file: its JSON, its buffers' bytes, where it lives.

    ``json`` is plain dicts and lists as :func:`json.loads` returns them; ``path`` names the
    file in error messages, ``base`` is the folder relative image URIs are resolved in, and
    ``size`` (file plus external buffers, in bytes) caps accessors that no bytes back.

    Examples
    --------
    >>> doc = Document({"asset": {"version": "2.0"}, "nodes": [{"name": "a"}]}, [], "x.gltf", Path("."), 0)
    >>> doc.item("nodes", 0, "scene")["name"], doc.items("meshes")
    ('a', [])
    """

    json: dict
    buffers: list[bytes]
    path: str
    base: Path
    size: int

    def accessor(self, index: Any, where: str) -> np.ndarray:
        """Decode ``accessors[index]`` (see :func:`rigkit.gltf.accessors.read_accessor`)."""
        return read_accessor(self.json, self.buffers, index, self.path, where=where, file_bytes=self.size)

    def items(self, kind: str) -> list:
        """The top-level array ``kind`` (empty when absent); GLTFError when it is not an array."""
        items = self.json.get(kind, [])
        if not isinstance(items, list):
            raise GLTFError(f"'{kind}' must be a JSON array", self.path)
        return items

    def item(self, kind: str, index: Any, where: str) -> dict:
        """``kind[index]`` as a dict; GLTFError naming ``where`` for a bad index or a non-object."""
        items = self.items(kind)
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(items):
            raise GLTFError(f"{where} refers to {kind}[{index!r}] but the file has {len(items)}", self.path)
        if not isinstance(items[index], dict):
            raise GLTFError(f"{kind}[{index}] is not a JSON object", self.path)
        return items[index]


def _parse_glb(data: bytes, path: str) -> tuple[dict, bytes | None]:
    if len(data) < 12:
        raise GLTFError(f"truncated GLB: {len(data)} bytes, the header alone needs 12", path)
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != GLB_MAGIC:
        raise GLTFError(f"bad GLB magic {magic!r} (expected b'glTF')", path)
    if version != 2:
        raise GLTFError(f"unsupported GLB container version {version} (only 2)", path)
    if length != len(data):
        kind = "truncated GLB" if length > len(data) else "GLB length mismatch"
        raise GLTFError(f"{kind}: header declares {length} bytes, the file has {len(data)}", path)
    pos, chunks = 12, []
    while pos < length:
        if pos + 8 > length:
            raise GLTFError(f"truncated GLB chunk header at byte {pos}", path)
        clen, ctype = struct.unpack_from("<II", data, pos)
        if pos + 8 + clen > length:
            raise GLTFError(f"GLB chunk at byte {pos} declares {clen} bytes, only {length - pos - 8} remain", path)
        chunks.append((ctype, data[pos + 8 : pos + 8 + clen]))
        pos += 8 + clen
    if not chunks or chunks[0][0] != CHUNK_JSON:
        raise GLTFError("GLB's first chunk is not JSON", path)
    bins = [c for t, c in chunks[1:] if t == CHUNK_BIN]
    if any(t == CHUNK_JSON for t, _ in chunks[1:]) or len(bins) > 1 or (bins and chunks[1][0] != CHUNK_BIN):
        raise GLTFError("GLB chunks out of order (one JSON chunk, then at most one BIN chunk)", path)
    return _parse_json(chunks[0][1], path), (bins[0] if bins else None)


def _parse_json(raw: bytes, path: str) -> dict:
    try:
        text = raw.decode("utf-8")
        doc = json.loads(text.lstrip("\ufeff"), parse_constant=_reject_constant)
    except UnicodeDecodeError as exc:
        raise GLTFError(f"JSON is not UTF-8 ({exc.reason} at byte {exc.start})", path) from None
    except json.JSONDecodeError as exc:
        raise GLTFError(f"invalid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}", path) from None
    except (RecursionError, ValueError) as exc:
        raise GLTFError(f"invalid JSON: {exc}", path) from None
    if not isinstance(doc, dict):
        raise GLTFError("the glTF JSON must be an object", path)
    asset = doc.get("asset")
    version = asset.get("version") if isinstance(asset, dict) else None
    if not isinstance(version, str):
        raise GLTFError("missing asset.version", path)
    if version.split(".")[0] != "2":
        raise GLTFError(f"unsupported glTF version {version!r} (only 2.x)", path)
    required = doc.get("extensionsRequired", [])
    if not isinstance(required, list):
        raise GLTFError("extensionsRequired must be an array", path)
    unsupported = [str(e) for e in required if not (isinstance(e, str) and e in SUPPORTED_REQUIRED)]
    if unsupported:
        raise GLTFError(f"requires unsupported extension(s): {', '.join(unsupported)}", path)
    return doc


def _reject_constant(name: str) -> NoReturn:
    raise ValueError(f"{name} is not valid JSON")


def read_document(path: str | os.PathLike) -> Document:
    """Parse the container and JSON of a ``.glb`` or ``.gltf`` file and load every buffer.

    Parameters
    ----------
    path : str or os.PathLike
        The file. A GLB is recognised by its magic bytes (or a ``.glb`` suffix); anything
        else is read as glTF JSON. Buffer URIs are resolved by :mod:`rigkit.gltf.uris`
        (data URIs, or files inside the file's folder).

    Returns
    -------
    Document
        The JSON (checked: an object with ``asset.version`` 2.x and no unsupported required
        extension) and each buffer's bytes, ``byteLength`` long.

    Raises
    ------
    GLTFError
        Naming the file and what is wrong with it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = write_gltf(folder / "empty.glb", {"scenes": [{}], "scene": 0}, BufferBuilder())
    >>> doc = read_document(folder / "empty.glb")
    >>> doc.json["asset"]["generator"], doc.buffers
    ('rigkit', [])
    """
    p = Path(path)
    spath = os.fspath(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise GLTFError(f"cannot read file ({exc.strerror or exc})", spath) from None
    if data[:4] == GLB_MAGIC or p.suffix.lower() == ".glb":
        doc, bin_chunk = _parse_glb(data, spath)
    else:
        doc, bin_chunk = _parse_json(data, spath), None
    buffers = []
    for i, buf in enumerate(doc.get("buffers", []) if isinstance(doc.get("buffers", []), list) else [None]):
        where = f"buffers[{i}]"
        if not isinstance(buf, dict):
            raise GLTFError(f"{where} is not a JSON object", spath)
        length = buf.get("byteLength")
        if isinstance(length, bool) or not isinstance(length, int) or length < 1:
            raise GLTFError(f"{where}.byteLength must be a positive integer, got {length!r}", spath)
        if "uri" in buf:
            blob, _ = load_uri(buf["uri"], p.parent, spath, where, length=length)  # no more than byteLength
        elif i == 0 and bin_chunk is not None:
            blob = bin_chunk
        else:
            raise GLTFError(f"{where} has no uri and there is no GLB BIN chunk for it", spath)
        if len(blob) < length:
            raise GLTFError(f"{where} declares {length} bytes but only {len(blob)} are present", spath)
        buffers.append(bytes(blob[:length]))
    return Document(doc, buffers, spath, p.parent, len(data) + sum(len(b) for b in buffers))


# --- writing ------------------------------------------------------------------------------


def _json_value(x: Any) -> Any:
    # numpy scalars reach the document from array code; they are plain numbers in JSON.
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    raise TypeError(f"{type(x).__name__} is not JSON serializable")


def _document_json(document: dict) -> bytes:
    try:
        return json.dumps(
            document, separators=(",", ":"), ensure_ascii=False, allow_nan=False, default=_json_value
        ).encode("utf-8")
    except ValueError as exc:  # NaN or infinity somewhere: glTF JSON cannot hold it
        raise ExportError(f"the document holds a non-finite number ({exc})") from None


def write_gltf(path: str | os.PathLike, document: dict, buffer: BufferBuilder) -> int:
    """Write ``document`` with ``buffer`` as its only buffer; returns the bytes written.

    Parameters
    ----------
    path : str or os.PathLike
        ``.glb``: one file (JSON chunk + BIN chunk). ``.gltf``: the JSON plus ``<stem>.bin``
        beside it. The files join the open :func:`rigkit.atomic.transaction` (else one of
        their own) and are committed together, the ``.gltf`` JSON last, so a failure leaves
        no partial file and keeps whatever was there before. An existing ``<stem>.bin`` that
        is not the buffer of an earlier export of this ``.gltf`` is refused
        (:func:`unrelated_sidecar`).
    document : dict
        The glTF JSON without ``buffers``, ``bufferViews`` and ``accessors``, which are filled
        in here (from ``buffer``), and ``asset``'s generator and version, which are set (the
        rest of an ``asset`` it holds, such as ``copyright``, is kept); ``document`` is
        updated in place.
    buffer : BufferBuilder
        The binary data with its views and accessors.

    Returns
    -------
    int
        Bytes written (both files for ``.gltf``).

    Raises
    ------
    ExportError
        For a wrong suffix, a missing folder, an unrelated ``<stem>.bin`` in the way or a
        non-finite number in the JSON.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "points.gltf"
    >>> buf = BufferBuilder()
    >>> _ = buf.add_accessor(np.zeros((3, 3), np.float32), minmax=True)
    >>> write_gltf(out, {"scenes": [{}]}, buf) > 0, sorted(p.name for p in out.parent.iterdir())
    (True, ['points.bin', 'points.gltf'])
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".glb", ".gltf"):
        raise ExportError("the output file must end in .glb or .gltf", path)
    if not p.parent.is_dir() and str(p.parent):
        raise ExportError(f"folder {p.parent} does not exist", path)
    blob_len = buffer.length + (-buffer.length % 4)
    # What the document's asset already says (copyright, extras, extensions) is kept.
    prior = document.get("asset")
    kept = {k: v for k, v in prior.items() if k not in ("generator", "version")} if isinstance(prior, dict) else {}
    document["asset"] = {"generator": GENERATOR, "version": "2.0", **kept}
    for key, items in (("accessors", buffer.accessors), ("bufferViews", buffer.views)):
        if items:
            document[key] = items
        else:
            document.pop(key, None)
    document.pop("buffers", None)
    if blob_len and suffix == ".gltf" and (other := unrelated_sidecar(p)) is not None:
        raise ExportError(f"{other} exists and is not the buffer of an earlier export of this file; move it", path)
    tx = current_transaction()
    if tx is None:
        with transaction() as tx:
            return _write_files(tx, p, document, buffer, blob_len)
    return _write_files(tx, p, document, buffer, blob_len)


def _write_files(tx: Transaction, p: Path, document: dict, buffer: BufferBuilder, blob_len: int) -> int:
    if p.suffix.lower() == ".glb":
        if blob_len:
            document["buffers"] = [{"byteLength": blob_len}]
        js = _document_json(document)
        js += b" " * (-len(js) % 4)
        total = 12 + 8 + len(js) + ((8 + blob_len) if blob_len else 0)
        with tx.open(p) as fh:
            fh.write(struct.pack("<4sII", GLB_MAGIC, 2, total) + struct.pack("<II", len(js), CHUNK_JSON))
            fh.write(js)
            if blob_len:
                fh.write(struct.pack("<II", blob_len, CHUNK_BIN))
                _write_chunks(fh, buffer)
        return total
    bin_path = p.with_suffix(".bin")
    if blob_len:
        document["buffers"] = [{"uri": quote(bin_path.name), "byteLength": blob_len}]
    js = _document_json(document)
    if blob_len:
        with tx.open(bin_path) as fb:
            _write_chunks(fb, buffer)
    tx.write(p, js)  # the commit renames the .gltf JSON last
    return len(js) + blob_len


def unrelated_sidecar(path: str | os.PathLike) -> Path | None:
    """The existing ``<stem>.bin`` that writing the ``.gltf`` ``path`` would wrongly replace, if any.

    A ``.bin`` beside ``path`` may be replaced only when it is the buffer of an earlier
    export of that same ``.gltf``: ``path`` exists, is glTF JSON, and one of its buffers'
    URIs names the ``.bin``. Any other existing ``.bin`` is someone else's file.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.gltf`` to be written (for any other suffix there is no sidecar: None).

    Returns
    -------
    pathlib.Path or None
        The ``.bin`` in the way, or None when there is none or it may be replaced.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "take.bin").write_bytes(b"someone else's")
    >>> unrelated_sidecar(folder / "take.gltf").name
    'take.bin'
    >>> buf = BufferBuilder()
    >>> _ = buf.add_accessor(np.zeros((3, 3), np.float32), minmax=True)
    >>> _ = write_gltf(folder / "mine.gltf", {"scenes": [{}]}, buf)
    >>> unrelated_sidecar(folder / "mine.gltf") is None  # an earlier export of mine.gltf
    True
    """
    p = Path(path)
    if p.suffix.lower() != ".gltf":
        return None
    bin_path = p.with_suffix(".bin")
    if not os.path.lexists(bin_path):
        return None
    try:
        doc = json.loads(p.read_bytes().decode("utf-8").lstrip("\ufeff"))
        uris = [b.get("uri") for b in doc.get("buffers", []) if isinstance(b, dict)]
    except (OSError, ValueError, AttributeError, TypeError, RecursionError):
        return bin_path
    if any(isinstance(u, str) and not u.startswith("data:") and unquote(u) == bin_path.name for u in uris):
        return None
    return bin_path


def _write_chunks(fh: BinaryIO, buffer: BufferBuilder) -> None:
    fh.writelines(buffer.chunks)
    fh.write(b"\0" * (-buffer.length % 4))
