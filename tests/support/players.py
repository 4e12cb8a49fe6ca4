"""What the tests check of any glTF player (three.js, Blender) playing one of rigkit's takes."""

from __future__ import annotations

import numpy as np

#: encodings whose stored values give the baked frames to float32 rounding
EXACT = ("morph", "skin+morph")


def check_plays_as_baked(shown: np.ndarray, frames, rig, encoding: str, report, who: str) -> None:
    """Assert a player showed ``frames`` of ``rig`` as exported with ``encoding``.

    ``shown`` (F, V, 3) is what the player drew at the frames' times; ``encoding`` names the
    export as the tests do ("skin+morph compressed" is not exact). The exact encodings
    must give the frames to 1e-5 of the bounding-box diagonal; the others what the export
    reported: its error is computed from the stored values, which is what a conformant player
    shows, so the gap must be within the report and at least half of it.
    """
    assert shown.shape == frames.positions.shape, who
    diag = rig.character.diagonal
    gap = float(np.linalg.norm(shown - frames.positions, axis=2).max())
    moved = float(np.linalg.norm(frames.positions - rig.character.vertices, axis=2).max())
    assert moved > 1e-2 * diag, who  # the take really moves the mesh
    if encoding in EXACT:
        assert gap <= 1e-5 * diag, (who, encoding, gap / diag)
    else:
        assert gap <= report.max_error + 1e-6 * diag, (who, encoding, gap / diag, report.relative_error)
        assert gap >= 0.5 * report.max_error, (who, encoding, gap / diag, report.relative_error)
