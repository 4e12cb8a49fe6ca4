"""Resolve glTF buffer and image URIs safely.

glTF URIs are either ``data:`` URIs (base64 payload; media types
``application/octet-stream``, ``application/gltf-buffer``, ``image/png`` ...) or
relative references to files beside the ``.gltf`` (RFC 3986, percent-encoded). A URI
that names a network location or an absolute path, or whose path leaves the file's
folder (``../``, symlinks out), is refused: opening a model must not read arbitrary
files or reach the network.

Files are opened only when they are regular files (a FIFO, a socket or a device inside
the folder is refused without blocking on it) and read only up to what is needed: at
most ``length`` bytes (a buffer's ``byteLength``) and never more than the read budget
that :func:`read_budget` installs (:class:`rigkit.gltf.load.Limits` ``.bytes``, the total
over the file and everything it references), or :data:`MAX_FILE_BYTES` without one.
"""

from __future__ import annotations

import base64
import binascii
import os
import re
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

from rigkit.errors import GLTFError

# The most bytes one referenced file may hold when no read budget is installed: 2 GiB,
# far beyond any real character's buffers (CesiumMan's are under 400 KB).
MAX_FILE_BYTES = 1 << 31


@dataclass
class ReadBudget:
    """Bytes still allowed to be read, and how to raise the limit (for the error message)."""

    remaining: int
    limit: int
    hint: str


_BUDGET: ContextVar[ReadBudget | None] = ContextVar("rigkit_gltf_read_budget", default=None)


@contextmanager
def read_budget(remaining: int, limit: int, hint: str) -> Iterator[ReadBudget]:
    """Cap the bytes :func:`read_file` reads inside the ``with`` block (all files together).

    Parameters
    ----------
    remaining : int
        Bytes that may still be read.
    limit : int
        The whole limit, for the error message; ``hint`` says how to raise it.

    Examples
    --------
    >>> with read_budget(10, 10, "raise it") as budget:
    ...     budget.remaining
    10
    """
    budget = ReadBudget(remaining, limit, hint)
    token = _BUDGET.set(budget)
    try:
        yield budget
    finally:
        _BUDGET.reset(token)


def read_file(target: Path, path: str | os.PathLike | None, where: str, *, length: int | None = None) -> bytes:
    """The bytes of a regular file, at most ``length`` of them, within the read budget.

    Parameters
    ----------
    target : Path
        The file (already resolved and checked to be inside the model's folder).
    path, where : str
        The model file and the field, for error messages.
    length : int, optional
        Read no more than this many bytes (a buffer's ``byteLength``); a longer file is
        not read to its end.

    Returns
    -------
    bytes
        ``min(file size, length)`` bytes.

    Examples
    --------
    >>> import tempfile
    >>> f = Path(tempfile.mkdtemp()) / "big.bin"
    >>> _ = f.write_bytes(b"0123456789")
    >>> read_file(f, "x.gltf", "buffers[0]", length=4)
    b'0123'
    """
    name = target.name
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; it is refused just below.
        fd = os.open(target, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise GLTFError(f"{where}: cannot read {name!r} ({exc.strerror or exc})", path) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise GLTFError(f"{where}: {name!r} is not a regular file (a FIFO, socket or device); refused", path)
        want = st.st_size if length is None else min(st.st_size, length)
        budget = _BUDGET.get()
        cap = MAX_FILE_BYTES if budget is None else budget.remaining
        if want > cap:
            limit = f"Limits.bytes = {budget.limit:,}; {budget.hint}" if budget else f"MAX_FILE_BYTES = {cap:,}"
            raise GLTFError(f"{where}: reading {want:,} bytes of {name!r} goes over {limit}", path)
        chunks, got = [], 0
        while got < want:
            chunk = os.read(fd, min(want - got, 1 << 24))
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
        if budget is not None:
            budget.remaining -= got
        return b"".join(chunks)
    except OSError as exc:
        raise GLTFError(f"{where}: cannot read {name!r} ({exc.strerror or exc})", path) from None
    finally:
        os.close(fd)


_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")


def decode_data_uri(uri: str, path: str | os.PathLike | None, where: str) -> tuple[bytes, str]:
    """Payload and media type of a base64 ``data:`` URI.

    Parameters
    ----------
    uri : str
        A ``data:[<media type>][;...];base64,<payload>`` URI.
    path, where : str
        The file and the field (``"buffers[0]"``), for error messages.

    Returns
    -------
    (bytes, str)
        The decoded payload and the media type (empty when the URI names none).

    Examples
    --------
    >>> decode_data_uri("data:application/octet-stream;base64,aGk=", "x.gltf", "buffers[0]")
    (b'hi', 'application/octet-stream')
    """
    head, sep, payload = uri.partition(",")
    if not sep:
        raise GLTFError(f"{where}: data URI has no ',' separating header and payload", path)
    params = head[5:].split(";")
    if "base64" not in params[1:]:
        raise GLTFError(f"{where}: only base64 data URIs are supported", path)
    try:
        data = base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise GLTFError(f"{where}: invalid base64 in data URI ({exc})", path) from None
    return data, params[0]


def resolve_file_uri(uri: str, base: Path, path: str | os.PathLike | None, where: str) -> Path:
    """The file a relative URI names inside ``base`` (the .gltf's folder), or GLTFError.

    Parameters
    ----------
    uri : str
        A relative, percent-encoded reference.
    base : Path
        The folder it is relative to.
    path, where : str
        The file and the field, for error messages.

    Returns
    -------
    Path
        Resolved (symlinks followed) and inside ``base``.

    Examples
    --------
    >>> import tempfile
    >>> base = Path(tempfile.mkdtemp())
    >>> resolve_file_uri("my%20mesh.bin", base, "x.gltf", "buffers[0]") == (base / "my mesh.bin").resolve()
    True
    >>> resolve_file_uri("../secret", base, "x.gltf", "buffers[0]")
    Traceback (most recent call last):
    rigkit.errors.GLTFError: x.gltf: buffers[0]: URI '../secret' leaves the file's folder; refused
    """
    if _SCHEME.match(uri) or uri.startswith("//"):
        raise GLTFError(f"{where}: URI {uri[:80]!r} names a network or non-file location; refused", path)
    rel = unquote(uri.split("#", 1)[0].split("?", 1)[0])
    if "\0" in rel:
        raise GLTFError(f"{where}: URI contains a NUL byte", path)
    target = inside_folder(rel, base)
    if isinstance(target, str):
        raise GLTFError(f"{where}: URI {uri[:80]!r} {target}; refused", path)
    return target


def inside_folder(rel: str, base: Path) -> Path | str:
    """``rel`` resolved inside the folder ``base``, or why it is refused.

    The one rule for every path a file names relative to its own folder (glTF URIs, a rig
    file's ``character``): no absolute path, no ``..`` component, and after symlinks are
    followed the target is still inside ``base``.

    Parameters
    ----------
    rel : str
        The relative path, already decoded.
    base : Path
        The folder it is relative to.

    Returns
    -------
    Path or str
        The resolved path, or a phrase saying why it is refused ("is an absolute path",
        "leaves the file's folder", "resolves outside the file's folder").

    Examples
    --------
    >>> import tempfile
    >>> base = Path(tempfile.mkdtemp())
    >>> inside_folder("a/b.glb", base) == (base / "a" / "b.glb").resolve()
    True
    >>> inside_folder("../b.glb", base), inside_folder("/dev/zero", base)
    ("leaves the file's folder", 'is an absolute path')
    """
    if "\0" in rel:
        return "contains a NUL byte"
    if rel.startswith(("/", "\\")) or os.path.isabs(rel) or re.match(r"^[A-Za-z]:", rel):
        return "is an absolute path"
    if ".." in re.split(r"[/\\]", rel):
        return "leaves the file's folder"
    base = base.resolve()
    target = (base / rel).resolve()
    if base != target and base not in target.parents:
        return "resolves outside the file's folder"
    return target


def load_uri(
    uri: object,
    base: Path,
    path: str | os.PathLike | None,
    where: str,
    *,
    max_bytes: int | None = None,
    length: int | None = None,
) -> tuple[bytes, str | None]:
    """The bytes a buffer/image URI refers to, and the data URI's media type (None for files).

    Parameters
    ----------
    uri : object
        The JSON value of a ``uri`` field (checked to be a non-empty string).
    base : Path
        The folder relative URIs are resolved in.
    path, where : str
        The file and the field, for error messages.
    max_bytes : int, optional
        Refuse a referenced file larger than this.
    length : int, optional
        Read at most this many bytes of a referenced file (a buffer's ``byteLength``).

    Returns
    -------
    (bytes, str or None)

    Examples
    --------
    >>> load_uri("data:text/plain;base64,aGk=", Path("."), "x.gltf", "images[0]")
    (b'hi', 'text/plain')
    """
    if not isinstance(uri, str) or not uri:
        raise GLTFError(f"{where}.uri must be a non-empty string", path)
    if uri[:5].lower() == "data:":
        return decode_data_uri(uri, path, where)
    target = resolve_file_uri(uri, base, path, where)
    if max_bytes is not None:
        try:
            size = target.stat().st_size
        except OSError as exc:
            raise GLTFError(f"{where}: cannot read {uri[:80]!r} ({exc.strerror or exc})", path) from None
        if size > max_bytes:
            raise GLTFError(f"{where}: {target.name} has {size} bytes, more than the {max_bytes} declared", path)
    return read_file(target, path, where, length=length), None
