"""GLSL 330 core sources of the preview: the shaded mesh, colored lines, round points.

Attribute locations are fixed with ``layout(location=...)`` so the vertex arrays in
``scene.py`` can be set up without asking the program.
"""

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
MESH_FRAGMENT = """#version 330 core
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in float v_scalar;
uniform vec3 eye;
uniform int mode;
uniform vec4 color;
uniform sampler2D albedo;
out vec4 frag;

vec3 heat(float t) {
    t = clamp(t, 0.0, 1.0);
    vec3 c0 = vec3(0.19, 0.07, 0.23), c1 = vec3(0.12, 0.56, 0.95), c2 = vec3(0.30, 0.95, 0.45);
    vec3 c3 = vec3(0.98, 0.75, 0.18), c4 = vec3(0.74, 0.10, 0.05);
    if (t < 0.25) return mix(c0, c1, t / 0.25);
    if (t < 0.50) return mix(c1, c2, (t - 0.25) / 0.25);
    if (t < 0.75) return mix(c2, c3, (t - 0.50) / 0.25);
    return mix(c3, c4, (t - 0.75) / 0.25);
}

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
