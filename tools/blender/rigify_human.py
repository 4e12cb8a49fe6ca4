"""Build a humanoid on Blender's Rigify "Human (metarig)" skeleton and write it as glTF.

Run inside Blender, headless:

    blender -b --factory-startup --python tools/blender/rigify_human.py -- OUT.glb [OPTION ...]

with OPTION among ``mixamo``, ``fingers``, ``tangents`` and one ANIMAL.

The tests use it for a character rigged the way many Blender users rig one: Rigify's bone
names (``spine.004``–``spine.006`` are the neck and the head, ``thigh.L``, ``shin.L``,
``upper_arm.L``, …) and its rest pose (knees slightly forward, elbows slightly back). The
face, fingers, heels and breast bones are removed (``fingers`` keeps the fingers and palms);
the body is a skin modifier along the remaining bones, weighted by bone envelopes (heat
weighting finds no solution on it), and
exported by Blender's own glTF exporter with the deform bones only. ``wolf``, ``horse``, ``cat``,
``bird`` or ``shark`` take that Rigify animal metarig instead (its names, toes, mane, fins).

With ``mixamo`` the bones take Mixamo's names (``mixamorig:Hips``, ``mixamorig:LeftUpLeg``,
``mixamorig:LeftLeg`` for the shin, ``mixamorig:LeftArm`` for the upper arm, …) and the
character is modelled in centimetres under an armature scaled by 0.01, as Mixamo's
characters come out of an FBX → glTF conversion. With ``tangents`` the body is UV-unwrapped
(smart projection) and exported with Blender's tangents, as a normal-mapped character is.
"""

from __future__ import annotations

import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1 :]
mixamo = "mixamo" in argv[1:]
# another of Rigify's metarigs ("wolf", "horse", "cat"): its own names, in metres
animal = next((a for a in argv[1:] if a in ("wolf", "horse", "cat", "bird", "shark")), None)
tangents = "tangents" in argv[1:]  # UV-unwrapped, exported with TANGENT
#: Rigify's metarig bone → Mixamo's name (the neck's two bones and the head become Neck, Head, HeadTop_End)
MIXAMO = {
    "spine": "Hips", "spine.001": "Spine", "spine.002": "Spine1", "spine.003": "Spine2",
    "spine.004": "Neck", "spine.005": "Head", "spine.006": "HeadTop_End",
    "shoulder": "Shoulder", "upper_arm": "Arm", "forearm": "ForeArm", "hand": "Hand",
    "thigh": "UpLeg", "shin": "Leg", "foot": "Foot", "toe": "ToeBase",
}  # fmt: skip
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.preferences.addon_enable(module="rigify")
getattr(bpy.ops.object, f"armature_{animal or 'human'}_metarig_add")()
arm = bpy.context.object

bpy.ops.object.mode_set(mode="EDIT")
bones = arm.data.edit_bones
face = bones.get("face")
if face is not None:
    for b in [face, *face.children_recursive]:
        bones.remove(b)
dropped = ("breast", "pelvis", "heel") if "fingers" in argv[1:] else ("f_", "thumb", "breast", "pelvis", "heel", "palm")
for b in list(bones):
    if b.name.startswith(dropped):
        bones.remove(b)
if mixamo:
    for b in list(bones):
        stem, _, side = b.name.partition(".")
        if b.name in MIXAMO:
            b.name = "mixamorig:" + MIXAMO[b.name]
        elif side in ("L", "R") and stem in MIXAMO:
            b.name = "mixamorig:" + ("Left" if side == "L" else "Right") + MIXAMO[stem]
bpy.ops.object.mode_set(mode="OBJECT")
unit = 100.0 if mixamo else 1.0  # centimetres under a 0.01 armature, or metres
if mixamo:
    arm.scale = (unit, unit, unit)
    bpy.ops.object.transform_apply(scale=True)

# the body: a polyline along every bone (a point every 5 cm), thickened by a skin modifier
points: list[tuple[float, float, float]] = []
edges: list[tuple[int, int]] = []
index: dict[tuple[float, float, float], int] = {}


def point(p) -> int:
    """The index of point ``p`` (rounded to 0.1 mm), added when new: bones that meet share it."""
    key = tuple(round(c, 4) for c in p)
    if key not in index:
        index[key] = len(points)
        points.append(tuple(p))
    return index[key]


for b in arm.data.bones:
    head, tail = arm.matrix_world @ b.head_local, arm.matrix_world @ b.tail_local
    n = max(1, int((tail - head).length / (0.05 * unit)))
    prev = point(head)
    for k in range(1, n + 1):
        cur = point(head + (tail - head) * (k / n))
        edges.append((prev, cur))
        prev = cur
mesh = bpy.data.meshes.new("body")
mesh.from_pydata(points, edges, [])
body = bpy.data.objects.new("body", mesh)
bpy.context.scene.collection.objects.link(body)
bpy.context.view_layer.objects.active = body
body.select_set(True)
body.modifiers.new("skin", "SKIN")
for v in body.data.skin_vertices[0].data:
    v.radius = (0.035 * unit, 0.035 * unit)
body.modifiers.new("smooth", "SUBSURF").levels = 1
bpy.ops.object.modifier_apply(modifier="skin")
bpy.ops.object.modifier_apply(modifier="smooth")

if tangents:  # UVs to derive tangents from: one smart projection of the whole body
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.uv.smart_project()
    bpy.ops.object.mode_set(mode="OBJECT")

bpy.ops.object.select_all(action="DESELECT")
body.select_set(True)
arm.select_set(True)
bpy.context.view_layer.objects.active = arm
bpy.ops.object.parent_set(type="ARMATURE_ENVELOPE")
if mixamo:
    arm.scale = (1.0 / unit, 1.0 / unit, 1.0 / unit)  # kept on the armature node, not applied
bpy.ops.export_scene.gltf(
    filepath=argv[0],
    export_format="GLB",
    export_animations=False,
    export_def_bones=True,
    export_tangents=tangents,  # Blender's own MikkTSpace tangents, as a normal-mapped asset has
)
