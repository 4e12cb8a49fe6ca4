"""Run the Khronos glTF-Validator (npm package ``gltf-validator``) through Node.js.

The validator is a JavaScript library, not part of the Python install. rigkit looks for
its ``node_modules`` folder in ``$RIGKIT_GLTF_VALIDATOR``, then in the repository's
``tools/gltf-validator`` (which ``.ci/run`` fills with a pinned version: ``npm ci`` there),
beside the installed package or under the current folder.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from rigkit.errors import RigkitError

_SCRIPT = Path(__file__).with_name("_validate.js")


def find_validator() -> Path | None:
    """Return the ``node_modules`` folder holding ``gltf-validator``, or None when absent.

    Looks in ``$RIGKIT_GLTF_VALIDATOR``, then in ``tools/gltf-validator`` of the repository
    (beside an editable install, or in the working folder); None also when node is missing.

    Returns
    -------
    Path or None

    Examples
    --------
    >>> found = find_validator()
    >>> found is None or (found / "gltf-validator").is_dir()
    True
    """
    if shutil.which("node") is None:
        return None
    candidates = []
    if os.environ.get("RIGKIT_GLTF_VALIDATOR"):
        candidates.append(Path(os.environ["RIGKIT_GLTF_VALIDATOR"]))
    # the repository's pinned copy: beside an editable install, or in the folder rigkit runs from
    for root in (Path(__file__).resolve().parents[2], Path.cwd()):
        candidates.append(root / "tools" / "gltf-validator" / "node_modules")
    for c in candidates:
        if (c / "gltf-validator").is_dir():
            return c
        if (c / "node_modules" / "gltf-validator").is_dir():
            return c / "node_modules"
    return None


@dataclass(frozen=True)
class ValidationReport:
    """The validator's verdict on one file; ``raw`` is its full JSON report.

    Examples
    --------
    >>> report = ValidationReport(errors=0, warnings=1, infos=0, hints=0)
    >>> report.ok, report.summary()
    (False, '0 errors, 1 warnings')
    """

    errors: int
    warnings: int
    infos: int
    hints: int
    messages: list[dict] = field(default_factory=list)
    raw: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when the file has no errors and no warnings."""
        return self.errors == 0 and self.warnings == 0

    def summary(self) -> str:
        """``"E errors, W warnings"`` and the codes of the errors and warnings."""
        codes = sorted({f"{m['code']}" for m in self.messages if m.get("severity", 3) <= 1})
        tail = f" ({', '.join(codes)})" if codes else ""
        return f"{self.errors} errors, {self.warnings} warnings{tail}"


def validate(path: str | os.PathLike, *, modules: Path | None = None, timeout: float = 120.0) -> ValidationReport:
    """Run the Khronos glTF-Validator on a ``.gltf`` or ``.glb`` file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    modules : Path, optional
        The ``node_modules`` folder holding ``gltf-validator`` (default: :func:`find_validator`).
    timeout : float
        Seconds to wait for node.

    Returns
    -------
    ValidationReport

    Raises
    ------
    RigkitError
        When the validator is not installed or fails to run.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from rigkit.gltf.container import write_gltf
    >>> from rigkit.gltf.accessors import BufferBuilder
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "empty.glb"
    >>> _ = write_gltf(out, {"scenes": [{}], "scene": 0}, BufferBuilder())
    >>> find_validator() is None or validate(out).errors == 0
    True
    """
    modules = modules or find_validator()
    if modules is None:
        raise RigkitError("the Khronos glTF-Validator is not installed (node + npm package gltf-validator)")
    proc = subprocess.run(
        ["node", str(_SCRIPT), str(modules), os.fspath(path)],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    if proc.returncode != 0:
        raise RigkitError(f"{os.fspath(path)}: glTF-Validator failed: {proc.stderr.strip()}")
    raw = json.loads(proc.stdout)
    issues = raw.get("issues", {})
    return ValidationReport(
        errors=issues.get("numErrors", 0),
        warnings=issues.get("numWarnings", 0),
        infos=issues.get("numInfos", 0),
        hints=issues.get("numHints", 0),
        messages=issues.get("messages", []),
        raw=raw,
    )
