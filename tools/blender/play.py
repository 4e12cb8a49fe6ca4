"""Play a glTF file in Blender and write the world-space vertices at the given times.

Run inside Blender (its own Python, ``bpy``), headless:

    blender -b --factory-startup --python tools/blender/play.py -- IN.glb OUT.f64 --times 0,0.5,1

Blender's own glTF importer loads the file, the first animation plays (the one it makes
active; ``--clip NAME`` plays the glTF animation of that name instead), and at each time
every mesh object is evaluated by Blender's depsgraph — shape keys, armature modifier,
object transforms — and its vertices are read in world space, turned back from Blender's
Z-up axes into glTF's Y-up ones. OUT receives float64 little
endian rows: the rest vertices first (the mesh data as imported, in world space), then one
block per time; the last line printed is JSON with the counts, the scene's frame rate and
the animations. Times convert to frames at the scene's rate (frame = time · fps, with a
subframe between whole frames), which is how the importer places glTF keys.

Debian's Blender 3.4 importer still writes ``numpy.bool``, which numpy 1.24 removed: the
alias is put back before importing (it names the builtin ``bool``, as it always did).
"""

from __future__ import annotations

import json
import math
import sys
import warnings

import bpy
import numpy

with warnings.catch_warnings():
    warnings.simplefilter("ignore", FutureWarning)
    if not hasattr(numpy, "bool"):
        numpy.bool = bool


def _to_gltf(co: numpy.ndarray) -> numpy.ndarray:
    """Blender's Z-up (x, y, z) is glTF's Y-up (x, z, −y)."""
    return numpy.stack([co[:, 0], co[:, 2], -co[:, 1]], axis=1)


def _world(obj, mesh) -> numpy.ndarray:
    co = numpy.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = numpy.array(obj.matrix_world)
    return co @ m[:3, :3].T + m[:3, 3]


def _choose(name: str) -> None:
    """Make glTF animation ``name`` the active action of every object (and shape key set) it moves.

    The importer keeps each animation as an NLA track of that name on what it animates, and
    makes the first one the active action.
    """
    found = False
    owners = [*bpy.data.objects, *bpy.data.shape_keys]
    for owner in owners:
        ad = owner.animation_data
        if ad is None:
            continue
        ad.action = None
        for track in ad.nla_tracks:
            if track.name == name and track.strips:
                ad.action, found = track.strips[0].action, True
    if not found:
        raise SystemExit(f"no animation named {name!r}")


def main(argv: list[str]) -> None:
    """Import ``argv[0]``, play it at ``--times`` and write the vertices to ``argv[1]``."""
    src, out = argv[0], argv[1]
    times = [float(t) for t in argv[argv.index("--times") + 1].split(",")] if "--times" in argv else [0.0]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=src)
    scene = bpy.context.scene
    if "--clip" in argv:
        _choose(argv[argv.index("--clip") + 1])
    fps = scene.render.fps / scene.render.fps_base
    meshes = [o for o in scene.objects if o.type == "MESH"]
    rest = numpy.concatenate([_to_gltf(_world(o, o.data)) for o in meshes])
    blocks = [rest]
    for t in times:
        f = t * fps
        whole = math.floor(f)
        scene.frame_set(whole, subframe=f - whole)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        rows = []
        for o in meshes:
            e = o.evaluated_get(depsgraph)
            mesh = e.to_mesh()
            rows.append(_to_gltf(_world(e, mesh)))
            e.to_mesh_clear()
        blocks.append(numpy.concatenate(rows))
    numpy.concatenate(blocks).astype("<f8").tofile(out)
    clips = [{"name": a.name, "frames": list(a.frame_range)} for a in bpy.data.actions]
    info = {"frames": len(times), "vertices": len(rest), "fps": fps, "meshes": [o.name for o in meshes], "clips": clips}
    print(json.dumps(info))


main(sys.argv[sys.argv.index("--") + 1 :])
