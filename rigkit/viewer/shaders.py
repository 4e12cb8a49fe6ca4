"""GLSL 330 core sources of the preview: the shaded mesh, colored lines, round points.

Attribute locations are fixed with ``layout(location=...)`` so the vertex arrays in
``scene.py`` can be set up without asking the program.
"""

import itertools

from rigkit.viewer.overlay import HEAT_STOPS

MESH_VERTEX = """#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in vec2 uv;
layout(location = 3) in float scalar;
uniform mat4 view_proj;
out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
out float v_scalar;
void main() {
    v_world = position;
    v_normal = normal;
    v_uv = uv;
    v_scalar = scalar;
    gl_Position = view_proj * vec4(position, 1.0);
}
"""

# Two lights (a key light from above and a headlight) with two-sided Lambert + a little
# Blinn specular. mode: 0 material, 1 texture, 2 heat map (turbo-like ramp), 3 flat color.
MESH_FRAGMENT_TEMPLATE = """#version 330 core
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in float v_scalar;
uniform vec3 eye;
uniform int mode;
uniform vec4 color;
uniform sampler2D albedo;
out vec4 frag;

{heat}
void main() {
    if (mode == 3) { frag = color; return; }
    vec3 n = normalize(v_normal);
    vec3 v = normalize(eye - v_world);
    if (dot(n, v) < 0.0) n = -n;
    vec3 base = color.rgb;
    if (mode == 1) base = texture(albedo, v_uv).rgb;
    else if (mode == 2) base = heat(v_scalar);
    vec3 key = normalize(vec3(0.4, 1.0, 0.6));
    float diffuse = 0.55 * max(dot(n, key), 0.0) + 0.35 * max(dot(n, v), 0.0);
    float spec = pow(max(dot(n, normalize(key + v)), 0.0), 48.0);
    vec3 c = base * (0.22 + diffuse) + 0.12 * spec;
    frag = vec4(pow(c, vec3(1.0 / 1.15)), 1.0);
}
"""


def heat_glsl(stops: tuple = HEAT_STOPS) -> str:
    """GLSL ``vec3 heat(float t)``: the piecewise-linear ramp through ``stops``."""
    lines = ["vec3 heat(float t) {", "    t = clamp(t, 0.0, 1.0);"]
    for (a, ca), (b, cb) in itertools.pairwise(stops):
        va, vb = (f"vec3({c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f})" for c in (ca, cb))
        lines.append(f"    if (t <= {b:.4f}) return mix({va}, {vb}, (t - {a:.4f}) / {b - a:.4f});")
    c = stops[-1][1]
    lines += [f"    return vec3({c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f});", "}"]
    return "\n".join(lines)


MESH_FRAGMENT = MESH_FRAGMENT_TEMPLATE.replace("{heat}", heat_glsl())

# The contact shadow: a decal on the ground plane, black with the shadow texture's
# darkness as its opacity (one channel, row = z, column = x).
GROUND_VERTEX = """#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec2 uv;
uniform mat4 view_proj;
out vec2 v_uv;
void main() {
    v_uv = uv;
    gl_Position = view_proj * vec4(position, 1.0);
}
"""

GROUND_FRAGMENT = """#version 330 core
in vec2 v_uv;
uniform sampler2D shadow;
out vec4 frag;
void main() {
    frag = vec4(0.0, 0.0, 0.0, texture(shadow, v_uv).r);
}
"""

LINE_VERTEX = """#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec4 color;
uniform mat4 view_proj;
out vec4 v_color;
void main() {
    v_color = color;
    gl_Position = view_proj * vec4(position, 1.0);
}
"""

LINE_FRAGMENT = """#version 330 core
in vec4 v_color;
out vec4 frag;
void main() { frag = v_color; }
"""

POINT_VERTEX = """#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec4 color;
layout(location = 2) in float size;
uniform mat4 view_proj;
out vec4 v_color;
void main() {
    v_color = color;
    gl_Position = view_proj * vec4(position, 1.0);
    gl_PointSize = size;
}
"""

# Round points with a dark rim: a disc cut out of the point sprite.
POINT_FRAGMENT = """#version 330 core
in vec4 v_color;
out vec4 frag;
void main() {
    float r = length(gl_PointCoord - vec2(0.5)) * 2.0;
    if (r > 1.0) discard;
    frag = r > 0.72 ? vec4(0.05, 0.05, 0.06, v_color.a) : v_color;
}
"""
