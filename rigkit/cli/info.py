"""``rigkit info FILE``: what is in a glTF file — meshes, materials, skins, joints, chains, animations.

The joint indices printed are those of the rigkit skeleton (the order
:func:`rigkit.gltf.load_character` gives, parents before children), which is what a rig
accepts when a chain's root or tip joint is given by index. The chains are the runs of
joints of :func:`rigkit.rig.limbs.candidate_chains`, with the limb names ``rigkit init``
would give them; the mesh pieces say which parts of the surface no chain moves.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from rigkit.geometry.mesh import connected_components, unreferenced_vertices, weld
from rigkit.gltf.container import Document
from rigkit.gltf.load import Limits, load_document
from rigkit.model import Character
from rigkit.rig.limbs import candidate_chains, find_limbs, moved_vertices


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``info`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "info",
        help="list a glTF file's meshes, skins, joints and animations",
        description="Print what a glTF (.glb/.gltf) file holds: meshes and primitives with vertex "
        "counts, materials, skins, the joint hierarchy (rigkit joint indices and names, "
        "as an indented tree), the joint chains a rig can use (with a suggested limb "
        "name, bones, length, the most key motors, vertices moved and whether the chain "
        "works as written), the mesh's connected pieces, and animations "
        "(names, channels, durations).",
    )
    p.add_argument("file", metavar="FILE", help="a .glb or .gltf file")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON instead")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the summary of ``args.file`` (as JSON with ``--json``); the exit code."""
    summary = describe(args.file)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
    return 0


# --- gathering -----------------------------------------------------------------------
# The loader has already checked what a character needs; the rest of the JSON (material
# factors, animations) is read tolerantly here: a field of the wrong type reads as absent.


def _name(item: object) -> str | None:
    n = item.get("name") if isinstance(item, dict) else None
    return n if isinstance(n, str) and n else None


def _dict(obj: object, key: str) -> dict:
    v = obj.get(key) if isinstance(obj, dict) else None
    return v if isinstance(v, dict) else {}


def _list(obj: object, key: str) -> list:
    v = obj.get(key) if isinstance(obj, dict) else None
    return v if isinstance(v, list) else []


def _index(v: object, n: int) -> int | None:
    return v if isinstance(v, int) and not isinstance(v, bool) and 0 <= v < n else None


def _number(v: object, default: float) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else default


def describe(path: str | os.PathLike, *, limits: Limits | None = None) -> dict:
    """A JSON-ready summary of a glTF file (raises :class:`~rigkit.errors.GLTFError`).

    ``limits`` (default :data:`rigkit.gltf.DEFAULT_LIMITS`) bounds what the file may make
    the reader allocate. Every pass over the joints and nodes is linear and iterative.
    """
    doc, character = load_document(path, limits=limits)
    js = doc.json
    asset = _dict(js, "asset")
    accessors = _list(js, "accessors")
    nodes = _list(js, "nodes")

    def count(index: object) -> int | None:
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
            prims.append(
                {
                    "index": pi,
                    "vertices": count(attrs.get("POSITION")),
                    "triangles": faces_of.get((mi, pi)),
                    "material": _index(
                        prim.get("material") if isinstance(prim, dict) else None, len(_list(js, "materials"))
                    ),
                    "attributes": sorted(attrs),
                    "morph_targets": len(_list(prim, "targets")),
                }
            )
        meshes.append({"index": mi, "name": _name(mesh), "primitives": prims})

    materials = []
    for i, mat in enumerate(_list(js, "materials")):
        pbr = _dict(mat, "pbrMetallicRoughness")
        materials.append(
            {
                "index": i,
                "name": _name(mat),
                "base_color_texture": "baseColorTexture" in pbr,
                "metallic": _number(pbr.get("metallicFactor"), 1.0),
                "roughness": _number(pbr.get("roughnessFactor"), 1.0),
            }
        )

    skin_list = _list(js, "skins")
    used_by: list[list[int]] = [[] for _ in skin_list]
    for n, node in enumerate(nodes):  # one pass over the nodes, not one per skin
        k = _index(node.get("skin") if isinstance(node, dict) else None, len(skin_list))
        if k is not None:
            used_by[k].append(n)
    skins = [
        {"index": i, "name": _name(skin), "joints": len(_list(skin, "joints")), "used_by_nodes": used_by[i]}
        for i, skin in enumerate(skin_list)
    ]

    joints = []
    sk = character.skeleton
    if sk is not None:
        parents = sk.parents.tolist()
        rest = sk.rest_positions.round(6).tolist()
        depth = [0] * len(sk)
        for j, p in enumerate(parents):  # parents come first
            depth[j] = 0 if p < 0 else depth[p] + 1
        for j, name in enumerate(sk.names):
            joints.append(
                {
                    "index": j,
                    "name": name,
                    "parent": parents[j],
                    "depth": depth[j],
                    "children": sk.children(j),
                    "position": rest[j],
                }
            )
    chains, moved = _chains(character)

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
        "pieces": _pieces(character, moved),
        "animations": animations,
        "character": {
            "vertices": character.n_vertices,
            "triangles": character.n_faces,
            "bounds": [[round(float(x), 6) for x in lo], [round(float(x), 6) for x in hi]],
            "notes": list(character.notes),
        },
    }


def _animation(doc: Document, i: int, anim: object, nodes: list) -> dict:
    """Channels (target node, path, key count) and duration (the last input time) of one animation."""
    samplers = _list(anim, "samplers")
    channels, t_end, keys = [], 0.0, 0
    for ch in _list(anim, "channels"):
        target = _dict(ch, "target")
        node = _index(target.get("node"), len(nodes))
        path = target.get("path") if isinstance(target.get("path"), str) else None
        entry = {
            "node": node,
            "node_name": None if node is None else _name(nodes[node]),
            "path": path,
            "interpolation": None,
            "keys": 0,
        }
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


def _chains(character: Character) -> tuple[list[dict], np.ndarray]:
    """The candidate chains, and the (V,) mask of vertices any of them moves.

    The chains come limbs first, then the others in skeleton order.
    """
    sk = character.skeleton
    if sk is None:
        return [], np.zeros(character.n_vertices, dtype=bool)
    candidates = candidate_chains(character)
    limb_of: dict[tuple[str, str], str] = {}
    for lb in find_limbs(character):  # a limb may stop short of its run's end (a leg at the ankle)
        runs = [c for c in candidates if c.root == lb.root and lb.tip in c.joints]
        if runs:
            best = min(runs, key=lambda c: (c.tip != lb.tip, len(c.joints)))
            limb_of.setdefault((best.root, best.tip), lb.name)
    rank = {key: i for i, key in enumerate(limb_of)}
    order = sorted(
        range(len(candidates)), key=lambda i: (rank.get((candidates[i].root, candidates[i].tip), len(rank)), i)
    )
    out = []
    for i in order:
        c = candidates[i]
        out.append(
            {
                "suggestion": limb_of.get((c.root, c.tip)),
                "root": c.root,
                "tip": c.tip,
                "root_index": sk.index(c.root),
                "tip_index": sk.index(c.tip),
                "joints": len(c.joints),
                "path": list(c.joints),
                "bones": c.bones,
                "length": round(c.length, 6),
                "max_keys": c.max_keys,
                "vertices": c.vertices,
                "works": c.works,
                "problem": c.problem,
                "end_site": None if c.end_site is None else [round(x, 6) for x in c.end_site],
            }
        )
    return out, moved_vertices(character, candidates)


def _pieces(character: Character, moved: np.ndarray) -> dict:
    """Connected pieces of the surface, and how many welded pieces no chain moves.

    The pieces are counted as stored and after welding coincident vertices (UV and normal
    seams split a real character's surface).
    """
    used = ~unreferenced_vertices(character.faces, character.n_vertices)
    _, labels = connected_components(character.faces, character.n_vertices)
    w = weld(character.vertices, character.faces)
    _, welded = connected_components(w.faces, len(w.vertices))
    welded = welded[w.index]  # per original vertex
    pieces = np.unique(welded[used])
    touched = np.unique(welded[used & moved])
    return {
        "stored": int(np.unique(labels[used]).size),
        "welded": int(pieces.size),
        "untouched": int(pieces.size - touched.size),
    }


# --- formatting ------------------------------------------------------------------------

MAX_INDENT = 32
"""Levels of the joint tree shown by indentation; deeper joints are labelled with their depth."""


def _q(name: object) -> str:
    return f'"{name}"' if name else "(unnamed)"


def _unnamed_clip(index: int) -> str:
    """An unnamed animation, with the name a rig file's ``base`` gives it (``rigkit.gltf.animation.clips``).

    Examples
    --------
    >>> _unnamed_clip(0)
    '(unnamed; base = "animation_0")'
    """
    return f'(unnamed; base = "animation_{index}")'


def format_summary(s: dict) -> str:
    """The human-readable report of :func:`describe`."""
    lines = [
        (
            f"{s['file']}: glTF {s['version']} ({s['format'].upper()}, {s['bytes']:,} bytes), "
            f"generator {_q(s['generator'])}, {s['nodes']} nodes"
        )
    ]
    c = s["character"]
    lo, hi = c["bounds"]
    size = [h - l_ for l_, h in zip(lo, hi, strict=True)]
    lines.append(
        f"rest pose: {c['vertices']:,} vertices, {c['triangles']:,} triangles, "
        f"size {size[0]:.3g} × {size[1]:.3g} × {size[2]:.3g}"
    )
    lines.append(f"meshes ({len(s['meshes'])}):")
    for m in s["meshes"]:
        lines.append(f"  [{m['index']}] {_q(m['name'])}: {len(m['primitives'])} primitive(s)")
        for p in m["primitives"]:
            tris = "?" if p["triangles"] is None else f"{p['triangles']:,}"
            verts = "?" if p["vertices"] is None else f"{p['vertices']:,}"
            morph = f", {p['morph_targets']} morph targets" if p["morph_targets"] else ""
            lines.append(
                f"      primitive {p['index']}: {verts} vertices, {tris} triangles, "
                f"material {p['material']}, {' '.join(p['attributes'])}{morph}"
            )
    lines.append(f"materials ({len(s['materials'])}):")
    for m in s["materials"]:
        tex = ", base colour texture" if m["base_color_texture"] else ""
        lines.append(f"  [{m['index']}] {_q(m['name'])}: metallic {m['metallic']:g}, roughness {m['roughness']:g}{tex}")
    lines.append(f"skins ({len(s['skins'])}):")
    for k in s["skins"]:
        lines.append(
            f"  [{k['index']}] {_q(k['name'])}: {k['joints']} joints, used by node(s) "
            f"{', '.join(map(str, k['used_by_nodes'])) or '-'}"
        )
    if s["joints"]:
        width = len(str(len(s["joints"]) - 1))
        lines.append(f"joints ({len(s['joints'])}; index name, indented by hierarchy):")
        by_index = {j["index"]: j for j in s["joints"]}
        # depth-first with an explicit stack: a chain thousands of joints deep needs no recursion
        stack = [(j["index"], 0) for j in reversed(s["joints"]) if j["parent"] < 0]
        while stack:
            j, depth = stack.pop()
            # the indent stops at MAX_INDENT levels (deeper joints say their depth), so the
            # listing stays linear in the joints however deep the hierarchy
            deeper = f"(depth {depth}) " if depth > MAX_INDENT else ""
            lines.append(f"  {'  ' * min(depth, MAX_INDENT)}{deeper}[{j:>{width}}] {by_index[j]['name']}")
            stack.extend((ch, depth + 1) for ch in reversed(by_index[j]["children"]))
    if not s["joints"]:
        lines.append("joints: none (no skin; a rig on this file needs explicit joint positions)")
    if s["chains"]:
        lines.append(
            "chains (runs of joints an IK chain can follow; works = at least one bone, none of zero "
            "length, at least 3 vertices weighted):"
        )
        rows = [("name", "root → tip", "joints", "bones", "length", "max keys", "vertices", "works")]
        for ch in s["chains"]:
            rows.append(
                (
                    ch["suggestion"] or "-",
                    f"{ch['root']} → {ch['tip']}",
                    str(ch["joints"]),
                    str(ch["bones"]),
                    f"{ch['length']:.4g}",
                    "-" if ch["max_keys"] is None else str(ch["max_keys"]),
                    f"{ch['vertices']:,}",
                    "yes" if ch["works"] else f"no: {ch['problem']}",
                )
            )
        widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]) - 1)]
        for r in rows:
            cells = [r[k].ljust(widths[k]) if k < 2 else r[k].rjust(widths[k]) for k in range(len(widths))]
            lines.append("  " + "  ".join(cells) + "  " + r[-1])
    pc = s["pieces"]
    lines.append(
        f"mesh pieces: {pc['stored']:,} as stored, {pc['welded']:,} after welding coincident vertices; "
        f"{pc['untouched']:,} {'touches' if pc['untouched'] == 1 else 'touch'} no chain"
    )
    lines.append(f"animations ({len(s['animations'])}):")
    for a in s["animations"]:
        paths = sorted({str(c["path"]) for c in a["channels"]})
        targets = {c["node"] for c in a["channels"]}
        name = _q(a["name"]) if a["name"] else _unnamed_clip(a["index"])
        lines.append(
            f"  [{a['index']}] {name}: {len(a['channels'])} channels "
            f"({', '.join(paths)}) on {len(targets)} node(s), {a['duration']:.3f} s, "
            f"up to {a['keys']} keys"
        )
    for note in c["notes"]:
        lines.append(f"note: {note}")
    return "\n".join(lines)
