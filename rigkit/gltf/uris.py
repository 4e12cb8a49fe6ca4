"""Resolve glTF buffer and image URIs safely.

glTF URIs are either ``data:`` URIs (base64 payload; media types
``application/octet-stream``, ``application/gltf-buffer``, ``image/png`` ...) or
relative references to files beside the ``.gltf`` (RFC 3986, percent-encoded). A URI
that names a network location or an absolute path, or whose path leaves the file's
folder (``../``, symlinks out), is refused: opening a model must not read arbitrary
files or reach the network.
"""

from __future__ import annotations

import base64
import binascii
import os
import re
from pathlib import Path
from urllib.parse import unquote

from rigkit.errors import GLTFError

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
    if rel.startswith(("/", "\\")) or os.path.isabs(rel) or re.match(r"^[A-Za-z]:", rel):
        raise GLTFError(f"{where}: URI {uri[:80]!r} is an absolute path; refused", path)
    parts = re.split(r"[/\\]", rel)
    if ".." in parts:
        raise GLTFError(f"{where}: URI {uri[:80]!r} leaves the file's folder; refused", path)
    base = base.resolve()
    target = (base / rel).resolve()
    if base != target and base not in target.parents:
        raise GLTFError(f"{where}: URI {uri[:80]!r} resolves outside the file's folder; refused", path)
    return target


def load_uri(
    uri: object, base: Path, path: str | os.PathLike | None, where: str, *, max_bytes: int | None = None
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
    try:
        size = target.stat().st_size
        if max_bytes is not None and size > max_bytes:
            raise GLTFError(f"{where}: {target.name} has {size} bytes, more than the {max_bytes} declared", path)
        return target.read_bytes(), None
    except GLTFError:
        raise
    except OSError as exc:
        raise GLTFError(f"{where}: cannot read {uri[:80]!r} ({exc.strerror or exc})", path) from None
