"""``rigkit info FILE``: what is in a glTF file — meshes, materials, skins, joints, animations.

The joint indices printed are those of the rigkit skeleton (the order
:func:`rigkit.gltf.load_character` gives, parents before children), which is what a rig
accepts when a chain's root or tip joint is given by index.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np
from rigkit.gltf import load_character
from rigkit.gltf.load import read_document


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "info",
        help="list a glTF file's meshes, skins, joints and animations",
        description="Print what a glTF (.glb/.gltf) file holds: meshes and primitives with vertex "
                    "counts, materials, skins, the joint hierarchy (rigkit joint indices and names, "
                    "as an indented tree), the joint chains a rig can use, and animations "
                    "(names, channels, durations).",
    )
    p.add_argument("file", metavar="FILE", help="a .glb or .gltf file")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON instead")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    summary = describe(args.file)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
    return 0


# --- gathering -----------------------------------------------------------------------
# The loader has already checked what a character needs; the rest of the JSON (material
# factors, animations) is read tolerantly here: a field of the wrong type reads as absent.

def _name(item) -> str | None:
    n = item.get("name") if isinstance(item, dict) else None
    return n if isinstance(n, str) and n else None


def _dict(obj, key: str) -> dict:
    v = obj.get(key) if isinstance(obj, dict) else None
    return v if isinstance(v, dict) else {}


def _list(obj, key: str) -> list:
    v = obj.get(key) if isinstance(obj, dict) else None
    return v if isinstance(v, list) else []


def _index(v, n: int) -> int | None:
    return v if isinstance(v, int) and not isinstance(v, bool) and 0 <= v < n else None


def _number(v, default: float) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else default


def describe(path: str | os.PathLike) -> dict:
    """A JSON-ready summary of a glTF file (raises :class:`~rigkit.errors.GLTFError`)."""

    doc = read_document(path)
    character = load_character(path)
    js = doc.json
    asset = _dict(js, "asset")
    accessors = _list(js, "accessors")
    nodes = _list(js, "nodes")

    def count(index) -> int | None:
        i = _index(index, len(accessors))
        acc = accessors[i] if i is not None else None
        c = acc.get("count") if isinstance(acc, dict) else None
        return c if isinstance(c, int) else None

    faces_of = {(p.mesh, p.primitive): p.face_stop - p.face_start for p in character.primitives}
    meshes = []
    for mi, mesh in enumerate(_list(js, "meshes")):
        prims = []
        for pi, prim in enumerate(_list(mesh, "primitives")):
            attrs = _dict(prim, "attributes")
            prims.append({
                "index": pi,
                "vertices": count(attrs.get("POSITION")),
                "triangles": faces_of.get((mi, pi)),
                "material": _index(prim.get("material") if isinstance(prim, dict) else None,
                                   len(_list(js, "materials"))),
                "attributes": sorted(attrs),
                "morph_targets": len(_list(prim, "targets")),
            })
        meshes.append({"index": mi, "name": _name(mesh), "primitives": prims})

    materials = []
    for i, mat in enumerate(_list(js, "materials")):
        pbr = _dict(mat, "pbrMetallicRoughness")
        materials.append({
            "index": i, "name": _name(mat),
            "base_color_texture": "baseColorTexture" in pbr,
            "metallic": _number(pbr.get("metallicFactor"), 1.0),
            "roughness": _number(pbr.get("roughnessFactor"), 1.0),
        })

    skins = []
    for i, skin in enumerate(_list(js, "skins")):
        used_by = [n for n, node in enumerate(nodes) if isinstance(node, dict) and node.get("skin") == i]
        skins.append({"index": i, "name": _name(skin), "joints": len(_list(skin, "joints")),
                      "used_by_nodes": used_by})

    joints, chains = [], []
    sk = character.skeleton
    if sk is not None:
        depth = np.zeros(len(sk), dtype=int)
        for j, p in enumerate(sk.parents):
            depth[j] = 0 if p < 0 else depth[p] + 1
        for j, name in enumerate(sk.names):
            joints.append({"index": j, "name": name, "parent": int(sk.parents[j]),
                           "depth": int(depth[j]), "children": sk.children(j),
                           "position": [round(float(x), 6) for x in sk.rest_positions[j]]})
        chains = _chains(sk)

    animations = [_animation(doc, i, anim, nodes) for i, anim in enumerate(_list(js, "animations"))]
    lo, hi = character.bounds
    return {
        "file": os.fspath(path),
        "format": "glb" if _magic(doc.path) == b"glTF" else "gltf",
        "bytes": os.path.getsize(doc.path),
        "generator": asset.get("generator") if isinstance(asset.get("generator"), str) else None,
        "version": asset.get("version") if isinstance(asset.get("version"), str) else None,
        "nodes": len(nodes),
        "meshes": meshes,
        "materials": materials,
        "skins": skins,
        "joints": joints,
        "chains": chains,
        "animations": animations,
        "character": {"vertices": character.n_vertices, "triangles": character.n_faces,
                      "bounds": [[round(float(x), 6) for x in lo], [round(float(x), 6) for x in hi]],
                      "notes": list(character.notes)},
    }


def _animation(doc, i: int, anim, nodes: list) -> dict:
    """Channels (target node, path, key count) and duration (the last input time) of one animation."""
    samplers = _list(anim, "samplers")
    channels, t_end, keys = [], 0.0, 0
    for ch in _list(anim, "channels"):
        target = _dict(ch, "target")
        node = _index(target.get("node"), len(nodes))
        path = target.get("path") if isinstance(target.get("path"), str) else None
        entry = {"node": node, "node_name": None if node is None else _name(nodes[node]), "path": path,
                 "interpolation": None, "keys": 0}
        s = _index(ch.get("sampler") if isinstance(ch, dict) else None, len(samplers))
        if s is not None and isinstance(samplers[s], dict):
            times = doc.accessor(samplers[s].get("input"), f"animations[{i}].samplers[{s}].input")
            interp = samplers[s].get("interpolation", "LINEAR")
            entry["interpolation"] = interp if isinstance(interp, str) else None
            entry["keys"] = int(times.size)
            keys = max(keys, int(times.size))
            if times.size:
                t_end = max(t_end, float(np.max(times)))
        channels.append(entry)
    return {"index": i, "name": _name(anim), "channels": channels, "duration": t_end, "keys": keys}


def _magic(path: str) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(4)


def _chains(sk) -> list[dict]:
    """Maximal runs of joints where each joint but the last has exactly one child (≥ 3 joints).

    These are the limbs a FABRIK chain can drive as they are (tails, tentacles, necks,
    arms): a run starts at a joint whose parent branches (or is absent) and follows single
    children down to a leaf or a branching joint.
    """
    n_children = np.bincount(sk.parents[sk.parents >= 0], minlength=len(sk))
    out = []
    for j in range(len(sk)):
        p = int(sk.parents[j])
        if p >= 0 and n_children[p] == 1:
            continue  # not the start of a run
        run = [j]
        while n_children[run[-1]] == 1:
            run.append(sk.children(run[-1])[0])
        if len(run) >= 3:
            length = float(np.sum(np.linalg.norm(np.diff(sk.rest_positions[run], axis=0), axis=1)))
            out.append({"root": sk.names[run[0]], "tip": sk.names[run[-1]],
                        "root_index": run[0], "tip_index": run[-1], "joints": len(run),
                        "length": round(length, 6)})
    out.sort(key=lambda c: (-c["joints"], c["root_index"]))
    return out


# --- formatting ------------------------------------------------------------------------

def _q(name) -> str:
    return f'"{name}"' if name else "(unnamed)"


def format_summary(s: dict) -> str:
    """The human-readable report of :func:`describe`."""
    lines = [f"{s['file']}: glTF {s['version']} ({s['format'].upper()}, {s['bytes']:,} bytes), "
             f"generator {_q(s['generator'])}, {s['nodes']} nodes"]
    c = s["character"]
    lo, hi = c["bounds"]
    size = [h - l_ for l_, h in zip(lo, hi)]
    lines.append(f"rest pose: {c['vertices']:,} vertices, {c['triangles']:,} triangles, "
                 f"size {size[0]:.3g} × {size[1]:.3g} × {size[2]:.3g}")
    lines.append(f"meshes ({len(s['meshes'])}):")
    for m in s["meshes"]:
        lines.append(f"  [{m['index']}] {_q(m['name'])}: {len(m['primitives'])} primitive(s)")
        for p in m["primitives"]:
            tris = "?" if p["triangles"] is None else f"{p['triangles']:,}"
            verts = "?" if p["vertices"] is None else f"{p['vertices']:,}"
            morph = f", {p['morph_targets']} morph targets" if p["morph_targets"] else ""
            lines.append(f"      primitive {p['index']}: {verts} vertices, {tris} triangles, "
                         f"material {p['material']}, {' '.join(p['attributes'])}{morph}")
    lines.append(f"materials ({len(s['materials'])}):")
    for m in s["materials"]:
        tex = ", base colour texture" if m["base_color_texture"] else ""
        lines.append(f"  [{m['index']}] {_q(m['name'])}: metallic {m['metallic']:g}, "
                     f"roughness {m['roughness']:g}{tex}")
    lines.append(f"skins ({len(s['skins'])}):")
    for k in s["skins"]:
        lines.append(f"  [{k['index']}] {_q(k['name'])}: {k['joints']} joints, used by node(s) "
                     f"{', '.join(map(str, k['used_by_nodes'])) or '-'}")
    if s["joints"]:
        width = len(str(len(s["joints"]) - 1))
        lines.append(f"joints ({len(s['joints'])}; index name, indented by hierarchy):")
        children = {j["index"]: j["children"] for j in s["joints"]}
        by_index = {j["index"]: j for j in s["joints"]}

        def walk(j: int, depth: int) -> None:
            lines.append(f"  {'  ' * depth}[{j:>{width}}] {by_index[j]['name']}")
            for ch in children[j]:
                walk(ch, depth + 1)

        for j in s["joints"]:
            if j["parent"] < 0:
                walk(j["index"], 0)
    if not s["joints"]:
        lines.append("joints: none (no skin; a rig on this file needs explicit joint positions)")
    if s["chains"]:
        lines.append("chains (joints in a row, each with one child — candidates for an IK chain):")
        for ch in s["chains"]:
            lines.append(f"  {ch['root']} → {ch['tip']}  (joints {ch['root_index']}–{ch['tip_index']}, "
                         f"{ch['joints']} joints, length {ch['length']:.3g})")
    lines.append(f"animations ({len(s['animations'])}):")
    for a in s["animations"]:
        paths = sorted({str(c["path"]) for c in a["channels"]})
        targets = {c["node"] for c in a["channels"]}
        lines.append(f"  [{a['index']}] {_q(a['name'])}: {len(a['channels'])} channels "
                     f"({', '.join(paths)}) on {len(targets)} node(s), {a['duration']:.3f} s, "
                     f"up to {a['keys']} keys")
    for note in c["notes"]:
        lines.append(f"note: {note}")
    return "\n".join(lines)
