"""Re-export a glTF file through Blender: import it, then write it with Blender's exporter.

Run inside Blender, headless:

    blender -b --factory-startup --python tools/blender/reexport.py -- IN.glb OUT.glb

The tests use it to get characters as Blender writes them — its node names, armature
hierarchy, split vertices and sampled animations — besides the files' own makers' ones.
Debian's Blender 3.4 importer still writes ``numpy.bool``: the alias is put back first.
"""

from __future__ import annotations

import sys
import warnings

import bpy
import numpy

with warnings.catch_warnings():
    warnings.simplefilter("ignore", FutureWarning)
    if not hasattr(numpy, "bool"):
        numpy.bool = bool

argv = sys.argv[sys.argv.index("--") + 1 :]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=argv[0])
bpy.ops.export_scene.gltf(filepath=argv[1], export_format="GLB")
