"""Draw a refshade export folder with a per-pixel GLSL shader (OpenGL through OSMesa).

    python examples/glsl/draw_export.py EXPORT_DIR OUT.png [--mistake viewer-reversed]

Reads only EXPORT_DIR/scene.json, mesh.json and mesh.bin; imports nothing of refshade's.
It is the kind of program a user writes to check a fragment shader: the lighting of OpenGL
2.1 section 2.14.1 evaluated at every fragment, from the eye-space position and the
renormalised interpolated normal (what refshade calls ``method = "phong"``), with either
highlight (Blinn's n.h, or Phong's r.v for ``specular = "phong"``). Export with
``--method phong`` for a scene drawn another way.

Needs PyOpenGL (3.1.10 or later for OSMesa), NumPy, Pillow and libOSMesa.
"""

from __future__ import annotations

import ctypes
import json
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

from OpenGL import GL, osmesa  # noqa: E402
from PIL import Image  # noqa: E402

VERTEX = """
#version 130
in vec3 position;
in vec3 normal;
in vec4 color;
in float material;
uniform mat4 view;
uniform mat4 projection;
out vec3 eye_position;
out vec3 eye_normal;
out vec4 vertex_color;
flat out int slot;
void main() {
    vec4 p = view * vec4(position, 1.0);
    eye_position = p.xyz / p.w;
    eye_normal = mat3(view) * normal;      // the view is a rotation and a translation
    vertex_color = color;
    slot = int(material + 0.5);
    gl_Position = projection * p;
}
"""

FRAGMENT = """
#version 130
#define LIGHTS {lights}
#define SLOTS {slots}
in vec3 eye_position;
in vec3 eye_normal;
in vec4 vertex_color;
flat in int slot;
out vec4 frag_color;

uniform vec4 light_position[LIGHTS];      // eye space, as glLight stores it
uniform vec3 light_ambient[LIGHTS], light_diffuse[LIGHTS], light_specular[LIGHTS];
uniform vec3 spot_direction[LIGHTS];
uniform float spot_exponent[LIGHTS], spot_cutoff[LIGHTS];
uniform vec3 attenuation[LIGHTS];
uniform int light_count;
uniform vec3 global_ambient;
uniform bool local_viewer, two_side, phong_highlight, viewer_reversed;
// per material slot, front [0] and back [1]
uniform vec3 m_ambient[2 * SLOTS], m_diffuse[2 * SLOTS], m_specular[2 * SLOTS], m_emission[2 * SLOTS];
uniform float m_shininess[2 * SLOTS];
uniform ivec4 m_tracks[2 * SLOTS];        // slots that follow the vertex colour (glColorMaterial)

float power(float x, float e) {           // 0^0 = 1, as GL's lighting reads it
    return e == 0.0 ? 1.0 : pow(max(x, 0.0), e);
}

void main() {
    bool back = two_side && !gl_FrontFacing;
    int m = 2 * slot + (back ? 1 : 0);
    vec3 n = eye_normal;
    float len = length(n);
    n = len > 0.0 ? n / len : vec3(0.0);
    if (back) n = -n;
    vec3 a_cm = m_tracks[m].x != 0 ? vertex_color.rgb : m_ambient[m];
    vec3 d_cm = m_tracks[m].y != 0 ? vertex_color.rgb : m_diffuse[m];
    vec3 s_cm = m_tracks[m].z != 0 ? vertex_color.rgb : m_specular[m];
    vec3 e_cm = m_tracks[m].w != 0 ? vertex_color.rgb : m_emission[m];
    vec3 p = eye_position;
    vec3 to_eye = local_viewer ? normalize(-p) : vec3(0.0, 0.0, 1.0);
    if (viewer_reversed) to_eye = -to_eye;    // a classic mistake, for the tests (--mistake)
    vec3 c = e_cm + a_cm * global_ambient;
    for (int i = 0; i < light_count; i++) {
        vec3 l;
        float att = 1.0;
        if (light_position[i].w != 0.0) {
            vec3 d = light_position[i].xyz / light_position[i].w - p;
            float dist = length(d);
            l = d / dist;
            att = 1.0 / (attenuation[i].x + attenuation[i].y * dist + attenuation[i].z * dist * dist);
        } else {
            l = normalize(light_position[i].xyz);
        }
        if (spot_cutoff[i] != 180.0) {
            float cosine = dot(-l, normalize(spot_direction[i]));
            att *= cosine >= cos(radians(spot_cutoff[i])) ? power(cosine, spot_exponent[i]) : 0.0;
        }
        float n_l = dot(n, l);
        float highlight = 0.0;
        if (n_l > 0.0) {
            float cosine = phong_highlight ? dot(2.0 * n_l * n - l, to_eye)
                                           : dot(n, normalize(l + to_eye));
            highlight = power(cosine, m_shininess[m]);
        }
        c += att * (a_cm * light_ambient[i] + max(n_l, 0.0) * d_cm * light_diffuse[i]
                    + highlight * s_cm * light_specular[i]);
    }
    frag_color = vec4(clamp(c, 0.0, 1.0), 1.0);
}
"""

TRACKS = {"ambient": (1, 0, 0, 0), "diffuse": (0, 1, 0, 0), "specular": (0, 0, 1, 0),
          "emission": (0, 0, 0, 1), "ambient_and_diffuse": (1, 1, 0, 0)}


def read_mesh(folder: Path) -> dict[str, np.ndarray]:
    header = json.loads((folder / "mesh.json").read_text())
    raw = (folder / "mesh.bin").read_bytes()
    out = {}
    for entry in header["arrays"]:
        dtype = {"float32": "<f4", "uint32": "<u4"}[entry["dtype"]]
        part = raw[entry["offset"]:entry["offset"] + entry["bytes"]]
        out[entry["name"]] = np.frombuffer(part, dtype=dtype).reshape(entry["shape"])
    return out


def compile_program(lights: int, slots: int) -> int:
    program = GL.glCreateProgram()
    fragment = FRAGMENT.replace("{lights}", str(lights)).replace("{slots}", str(slots))
    for kind, source in ((GL.GL_VERTEX_SHADER, VERTEX), (GL.GL_FRAGMENT_SHADER, fragment)):
        shader = GL.glCreateShader(kind)
        GL.glShaderSource(shader, source)
        GL.glCompileShader(shader)
        if not GL.glGetShaderiv(shader, GL.GL_COMPILE_STATUS):
            sys.exit(f"draw_export: shader: {GL.glGetShaderInfoLog(shader).decode()}")
        GL.glAttachShader(program, shader)
    for index, name in enumerate(("position", "normal", "color", "material")):
        GL.glBindAttribLocation(program, index, name)
    GL.glLinkProgram(program)
    if not GL.glGetProgramiv(program, GL.GL_LINK_STATUS):
        sys.exit(f"draw_export: link: {GL.glGetProgramInfoLog(program).decode()}")
    return program


def set_uniforms(program: int, state: dict, mistake: str | None = None) -> None:
    def location(name: str) -> int:
        return GL.glGetUniformLocation(program, name)

    def matrix(name: str, rows: list) -> None:
        GL.glUniformMatrix4fv(location(name), 1, GL.GL_TRUE, np.asarray(rows, np.float32))

    matrix("view", state["view"]["matrix"])
    matrix("projection", state["projection"]["matrix"])
    lights = state["lights"]
    GL.glUniform1i(location("light_count"), len(lights))
    for i, light in enumerate(lights):
        eye = light["eye_space"]
        GL.glUniform4fv(location(f"light_position[{i}]"), 1, eye["position"])
        GL.glUniform3fv(location(f"spot_direction[{i}]"), 1, eye["spot_direction"])
        for key in ("ambient", "diffuse", "specular"):
            GL.glUniform3fv(location(f"light_{key}[{i}]"), 1, light[key][:3])
        GL.glUniform1f(location(f"spot_exponent[{i}]"), light["spot_exponent"])
        GL.glUniform1f(location(f"spot_cutoff[{i}]"), light["spot_cutoff"])
        GL.glUniform3f(location(f"attenuation[{i}]"), light["constant_attenuation"],
                       light["linear_attenuation"], light["quadratic_attenuation"])
    model = state["light_model"]
    GL.glUniform3fv(location("global_ambient"), 1, model["ambient"][:3])
    GL.glUniform1i(location("local_viewer"), int(model["local_viewer"]))
    GL.glUniform1i(location("two_side"), int(model["two_side"]))
    GL.glUniform1i(location("phong_highlight"), int(state["specular_model"] == "phong"))
    GL.glUniform1i(location("viewer_reversed"), int(mistake == "viewer-reversed"))
    for slot, material in enumerate(state["materials"]):
        cm = material["color_material"]
        for side, key in enumerate(("front", "back")):
            m = 2 * slot + side
            for name in ("ambient", "diffuse", "specular", "emission"):
                GL.glUniform3fv(location(f"m_{name}[{m}]"), 1, material[key][name][:3])
            GL.glUniform1f(location(f"m_shininess[{m}]"), material[key]["shininess"])
            follows = cm is not None and cm["face"] in (key, "front_and_back")
            GL.glUniform4i(location(f"m_tracks[{m}]"), *(TRACKS[cm["mode"]] if follows else (0, 0, 0, 0)))


def draw(folder: Path, out: Path, mistake: str | None = None) -> None:
    state = json.loads((folder / "scene.json").read_text())
    if state["refshade_method"] != "phong":
        sys.exit(f"draw_export: {folder}: drawn by {state['refshade_method']}; this example shades "
                 "per pixel: export with --method phong")
    mesh = read_mesh(folder)
    _, _, vw, vh = state["viewport"]
    context = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
    buffer = (ctypes.c_ubyte * (vw * vh * 4))()
    if not context or not osmesa.OSMesaMakeCurrent(context, buffer, GL.GL_UNSIGNED_BYTE, vw, vh):
        sys.exit("draw_export: cannot make an OSMesa context")
    program = compile_program(max(len(state["lights"]), 1), max(len(state["materials"]), 1))
    GL.glUseProgram(program)
    set_uniforms(program, state, mistake)
    GL.glViewport(0, 0, vw, vh)
    GL.glClearColor(*state["clear_color"])
    GL.glEnable(GL.GL_DEPTH_TEST)
    GL.glDepthFunc(GL.GL_LESS)
    GL.glFrontFace(GL.GL_CCW)
    if state["cull"] != "none":
        GL.glEnable(GL.GL_CULL_FACE)
        GL.glCullFace(GL.GL_BACK if state["cull"] == "back" else GL.GL_FRONT)
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    count = len(mesh["positions"])
    slot = np.zeros(count, np.float32)
    slot[mesh["faces"].ravel()] = np.repeat(mesh["materials"].ravel(), 3)
    colors = mesh.get("colors", np.ones((count, 4), np.float32))
    for index, values in enumerate((mesh["positions"], mesh["normals"], colors, slot)):
        values = np.ascontiguousarray(values, np.float32)
        GL.glEnableVertexAttribArray(index)
        GL.glVertexAttribPointer(index, 1 if values.ndim == 1 else values.shape[1], GL.GL_FLOAT,
                                 GL.GL_FALSE, 0, values)
    faces = np.ascontiguousarray(mesh["faces"], np.uint32)
    GL.glDrawElements(GL.GL_TRIANGLES, faces.size, GL.GL_UNSIGNED_INT, faces)
    GL.glFinish()
    GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
    rgb = GL.glReadPixels(0, 0, vw, vh, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
    samples = np.frombuffer(rgb, np.uint8).reshape(vh, vw, 3)[::-1].astype(np.float64)
    ss = state["supersample"]
    w, h = vw // ss, vh // ss
    pixels = samples.reshape(h, ss, w, ss, 3).mean(axis=(1, 3))      # a box filter, as refshade's
    Image.fromarray(np.rint(pixels).astype(np.uint8)).save(out)
    osmesa.OSMesaDestroyContext(context)


if __name__ == "__main__":
    arguments = sys.argv[1:]
    made = None
    if len(arguments) == 4 and arguments[2] == "--mistake" and arguments[3] == "viewer-reversed":
        made, arguments = arguments[3], arguments[:2]
    if len(arguments) != 2:
        sys.exit("usage: draw_export.py EXPORT_DIR OUT.png [--mistake viewer-reversed]")
    draw(Path(arguments[0]), Path(arguments[1]), made)
