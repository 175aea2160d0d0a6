"""Everything another renderer needs to draw exactly refshade's scene (``refshade export``).

The folder holds, beside a ``README.txt`` that says what each file is:

* ``gl.txt``: the fixed-function state as a GL program sets it, one call per line in the
  order it makes them (:func:`gl_calls`), readable with ``sscanf``;
* ``scene.json``: the same state as JSON, with the eye-space values GL stores, each
  material's glMaterial parameters front and back, and what fixed function cannot express;
* ``mesh.bin`` + ``mesh.json``: every triangle exactly as refshade draws it, raw little-endian
  float32 / uint32 arrays (:data:`MESH_ARRAYS`), and ``scene.gltf`` + ``scene.glb.bin``: the
  same as glTF 2.0 with refshade's state under ``extras``;
* ``reference.png`` (16-bit), ``reference.exr``: refshade's image;
* ``matrices.json`` (:func:`refshade.matrices`);
* ``vertices.npy`` / ``vertices.bin``: the lit colour of every vertex, front and back,
  as OpenGL 2.1's per-vertex lighting (section 2.14.1) computes it, clamped (2.14.8).

Positions and normals are in world coordinates (each object's modelling transform
applied, as refshade draws them), so every object's modelview matrix is the view matrix.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._eye_space import as_scene, local_viewer, matrices, prepare, tessellate
from .._pipeline import with_overrides
from ..mesh import Mesh
from ..scene import Scene
from ..shading import vertex_colors
from ..transforms import look_at

FORMAT = "refshade-export 1"
MESH_ARRAYS = (("positions", "float32", 3), ("normals", "float32", 3), ("colors", "float32", 4),
               ("faces", "uint32", 3), ("materials", "uint32", 1))
"""``mesh.bin``: these arrays one after the other, each ``count x width`` values (vertices
for the first three, triangles for the last two), little-endian; ``colors`` only where
``mesh.json`` says so."""
FILES = ("README.txt", "gl.txt", "scene.json", "mesh.bin", "mesh.json", "scene.gltf",
         "scene.glb.bin", "reference.png", "reference.exr", "matrices.json", "vertices.npy",
         "vertices.bin")


def _floats(values: Any) -> list[float]:
    return [float(v) for v in values]


def _frustum(scene: Scene) -> tuple[str, list[float]]:
    """glFrustum's or glOrtho's arguments for the scene's camera (gluPerspective, GLU 1.3
    section 4.1: top = near tan(fovy / 2), right = top * aspect)."""
    cam, aspect = scene.camera, scene.image.width / scene.image.height
    if cam.orthographic:
        top = cam.height / 2.0
        return "ortho", [-top * aspect, top * aspect, -top, top, cam.near, cam.far]
    top = cam.near * math.tan(math.radians(cam.fovy) / 2.0)
    return "frustum", [-top * aspect, top * aspect, -top, top, cam.near, cam.far]


def _material(m: Any) -> dict[str, Any]:
    return {"ambient": _floats(m.ambient), "diffuse": _floats(m.diffuse),
            "specular": _floats(m.specular), "emission": _floats(m.emission),
            "shininess": float(m.shininess)}


def materials_of(meshes: list[Mesh]) -> list[dict[str, Any]]:
    """Each material slot in drawing order (the ``materials`` index of ``mesh.bin``): its
    glMaterialfv parameters front and back and its glColorMaterial (or null)."""
    table = []
    for mesh in meshes:
        cm = mesh.color_material if mesh.colors is not None else None
        for front, back in zip(mesh.materials, mesh.back_materials):
            table.append({"front": _material(front), "back": _material(back),
                          "color_material": None if cm is None else {"face": cm.face,
                                                                      "mode": cm.mode}})
    return table


GL_MAX_SHININESS = 128.0
"""OpenGL 2.1, section 2.14.2 (table 2.11): GL_SHININESS outside [0, 128] is an error."""


def _steepest(meshes: list[Mesh]) -> float:
    return max((m.shininess for mesh in meshes for m in (*mesh.materials, *mesh.back_materials)),
               default=0.0)


def not_expressible(scene: Scene, meshes: list[Mesh] | None = None) -> list[str]:
    """What of the scene fixed-function OpenGL 2.1 cannot draw as refshade does."""
    shading, reasons = scene.shading, []
    steepest = _steepest(tessellate(scene) if meshes is None else meshes)
    if steepest > GL_MAX_SHININESS:
        reasons.append(f"shininess {steepest:g}: GL_SHININESS is limited to [0, 128] (2.14.2)")
    if shading.method == "phong":
        reasons.append("method phong: per-pixel lighting needs a shader (export with --method gouraud "
                       "for fixed function)")
    if shading.method == "exact":
        reasons.append("method exact: rays against the analytic surfaces, not triangles")
    if shading.method == "flat" and shading.flat == "polygon":
        reasons.append("flat polygon: lit at the centroid with the face normal (GL_FLAT lights the "
                       "last vertex: --flat provoking)")
    if shading.specular == "phong":
        reasons.append("specular phong: (r.v)^s, not GL's (n.h)^s (--specular blinn)")
    if shading.color_mode == "index":
        reasons.append("colour-index lighting")
    return reasons


def gl_state(scene: Scene, meshes: list[Mesh]) -> dict[str, Any]:
    """The GL state that draws ``scene``, in the order a program sets it (``scene.json``)."""
    view = look_at(scene.camera.eye, scene.camera.target, scene.camera.up)
    kind, args = _frustum(scene)
    eye = matrices(scene)
    shading, model = scene.shading, scene.light_model
    ss = shading.supersample
    lights = []
    for i, (light, stored) in enumerate(zip(scene.lights, eye["lights"])):
        gl = light.resolved(i)
        lights.append({
            "index": i, "enable": True,
            "world_space": {"position": _floats(gl.position),
                            "spot_direction": _floats(gl.spot_direction)},
            "after_view": {"position": _floats(gl.position),
                           "spot_direction": _floats(gl.spot_direction)},
            "ambient": _floats(gl.ambient), "diffuse": _floats(gl.diffuse),
            "specular": _floats(gl.specular),
            "spot_exponent": float(gl.spot_exponent), "spot_cutoff": float(gl.spot_cutoff),
            "constant_attenuation": float(gl.constant_attenuation),
            "linear_attenuation": float(gl.linear_attenuation),
            "quadratic_attenuation": float(gl.quadratic_attenuation),
            "eye_space": {"position": stored["position"], "spot_direction": stored["spot_direction"]}})
    return {
        "viewport": [0, 0, scene.image.width * ss, scene.image.height * ss],
        "supersample": ss,
        "image": [scene.image.width, scene.image.height],
        "projection": {kind: args, "matrix": eye["projection"]},
        "view": {"look_at": {"eye": _floats(scene.camera.eye), "target": _floats(scene.camera.target),
                             "up": _floats(scene.camera.up)},
                 "matrix": [[float(v) for v in row] for row in view]},
        "model": "identity: positions are in world coordinates (each object's transform applied)",
        "lights": lights,
        "light_model": {"ambient": _floats(model.ambient), "local_viewer": bool(local_viewer(scene)),
                        "two_side": bool(model.two_side)},
        "shade_model": "flat" if shading.method == "flat" else "smooth",
        "refshade_method": shading.method, "specular_model": shading.specular,
        "cull": shading.cull, "front_face": "ccw",
        "clear_color": _floats(scene.image.background) + [1.0],
        "depth": {"test": "less", "range": [0.0, 1.0], "clear": 1.0},
        "materials": materials_of(meshes),
        "not_expressible": not_expressible(scene, meshes),
        "deprecated": {"lights[].after_view": "the same values as lights[].world_space, under "
                                              "its old name; read world_space (after_view goes "
                                              "in the next release)"},
    }


def gl_calls(state: dict[str, Any], mesh: dict[str, Any]) -> str:
    """``gl.txt``: one GL call per line, ``name args...``, in the order a program makes them;
    matrices column-major, as glLoadMatrixf takes them."""
    def numbers(values: Any) -> str:
        return " ".join(repr(float(v)) for v in values)

    kind = "frustum" if "frustum" in state["projection"] else "ortho"
    lines = [f"# {FORMAT}: GL calls in order (README.txt); matrices column-major",
             f"viewport {' '.join(str(v) for v in state['viewport'])}",
             f"supersample {state['supersample']}",
             f"clear_color {numbers(state['clear_color'])}",
             f"{kind} {numbers(state['projection'][kind])}",
             f"view {numbers(np.asarray(state['view']['matrix']).T.ravel())}",
             f"shade_model {state['shade_model']}", f"cull {state['cull']}",
             f"front_face {state['front_face']}",
             f"light_model_ambient {numbers(state['light_model']['ambient'])}",
             f"light_model_local_viewer {int(state['light_model']['local_viewer'])}",
             f"light_model_two_side {int(state['light_model']['two_side'])}"]
    for light in state["lights"]:
        i = light["index"]
        lines += [f"light {i} position {numbers(light['world_space']['position'])}",
                  f"light {i} spot_direction {numbers(light['world_space']['spot_direction'])}"]
        lines += [f"light {i} {key} {numbers(light[key])}" for key in ("ambient", "diffuse", "specular")]
        lines += [f"light {i} {key} {light[key]!r}" for key in (
            "spot_exponent", "spot_cutoff", "constant_attenuation", "linear_attenuation",
            "quadratic_attenuation")]
    for m, material in enumerate(state["materials"]):
        for side in ("front", "back"):
            for key, value in material[side].items():
                lines.append(f"material {m} {side} {key} "
                             f"{numbers(value if isinstance(value, list) else [value])}")
        cm = material["color_material"]
        lines.append(f"color_material {m} " + ("none" if cm is None else f"{cm['face']} {cm['mode']}"))
    lines.append(f"mesh mesh.bin {mesh['vertices']} {mesh['triangles']} {int(mesh['colors'])}")
    return "\n".join(lines) + "\n"


def mesh_arrays(meshes: list[Mesh]) -> dict[str, np.ndarray]:
    """Every object's triangles as one mesh in drawing order (:data:`MESH_ARRAYS`)."""
    positions, normals, colors, faces, materials = [], [], [], [], []
    vertex = material = 0
    any_colors = any(m.colors is not None for m in meshes)
    for mesh in meshes:
        positions.append(mesh.positions)
        normals.append(mesh.normals)
        if any_colors:
            colors.append(mesh.colors if mesh.colors is not None
                          else np.ones((len(mesh.positions), 4)))
        faces.append(mesh.faces + vertex)
        materials.append(mesh.material_ids + material)
        vertex += len(mesh.positions)
        material += len(mesh.materials)

    def cat(parts: list[np.ndarray], width: int, dtype: str) -> np.ndarray:
        stacked = np.concatenate(parts) if parts else np.zeros((0, width))
        return np.ascontiguousarray(stacked.reshape(-1, width), dtype=dtype)

    arrays = {"positions": cat(positions, 3, "<f4"), "normals": cat(normals, 3, "<f4"),
              "faces": cat(faces, 3, "<u4"), "materials": cat(materials, 1, "<u4")}
    if any_colors:
        arrays["colors"] = cat(colors, 4, "<f4")
    return arrays


def mesh_header(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """``mesh.json``: each array's byte offset, dtype and shape in ``mesh.bin``."""
    offset, layout = 0, []
    for name, dtype, width in MESH_ARRAYS:
        if name not in arrays:
            continue
        a = arrays[name]
        layout.append({"name": name, "dtype": dtype, "shape": [len(a), width], "offset": offset,
                       "bytes": a.nbytes})
        offset += a.nbytes
    return {"written_by": "refshade", "format": FORMAT, "byte_order": "little",
            "vertices": len(arrays["positions"]), "triangles": len(arrays["faces"]),
            "colors": "colors" in arrays, "arrays": layout}


def lit_vertices(scene: Scene, change: Any = None, flaws: int = 0) -> np.ndarray:
    """(V, 2, 3): every vertex of the scene's meshes (the export's order) lit as a front face
    draws it (its front material and normal) and as a back face draws it: under two-sided
    lighting the back material with the normal reversed, else the front colour again (OpenGL
    2.1, 2.14.1); clamped to [0, 1] (2.14.8). ``change`` and ``flaws`` make a catalogue
    mistake."""
    view = look_at(scene.camera.eye, scene.camera.target, scene.camera.up)
    data = prepare(scene, tessellate(scene), view, scene.shading.specular)
    if change is not None:
        data = change(data)
    every = np.arange(len(data.positions))
    if not len(every):
        return np.zeros((0, 2, 3))
    front = vertex_colors(data, every, back=False, flaws=flaws)
    back = vertex_colors(data, every, back=True, flaws=flaws) if data.two_side else front
    return np.stack([front, back], axis=1).astype(np.float64)


def _column_major(matrix: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(matrix, dtype=np.float64).T.ravel()]


def _facing(z_axis: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """A rigid 4 x 4 transform whose local +Z is ``z_axis`` (unit), placed at ``origin``:
    glTF cameras and lights look down their local -Z (glTF 2.0, 3.10.1; KHR_lights_punctual)."""
    helper = np.array([0.0, 1.0, 0.0]) if abs(z_axis[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x_axis = np.cross(helper, z_axis)
    x_axis /= np.linalg.norm(x_axis)
    matrix = np.eye(4)
    matrix[:3, 0], matrix[:3, 1], matrix[:3, 2], matrix[:3, 3] = (
        x_axis, np.cross(z_axis, x_axis), z_axis, origin)
    return matrix


def unit_normals(positions: np.ndarray, normals: np.ndarray, faces: np.ndarray
                 ) -> tuple[np.ndarray, int]:
    """``normals`` with every zero one replaced by the unit normal of the first face that
    uses its vertex ((0, 0, 1) where that face has no area either), and how many were: glTF
    2.0 requires unit normals (section 3.7.2.1, NORMAL)."""
    zero = ~np.any(normals != 0, axis=1)
    if not zero.any():
        return normals, 0
    out = np.array(normals, dtype=np.float64)
    corners = faces.ravel()
    vertex, first = np.unique(corners, return_index=True)
    face_of = np.full(len(normals), -1, dtype=np.int64)
    face_of[vertex] = first // 3
    for v in np.flatnonzero(zero):
        n = np.array([0.0, 0.0, 1.0])
        if face_of[v] >= 0:
            a, b, c = positions[faces[face_of[v]]].astype(np.float64)
            cross = np.cross(b - a, c - a)
            length = float(np.linalg.norm(cross))
            if length > 0.0:
                n = cross / length
        out[v] = n
    return np.ascontiguousarray(out, dtype=normals.dtype), int(zero.sum())


def gltf_camera(state: dict[str, Any]) -> tuple[dict[str, Any], list[float]]:
    """The scene's camera as a glTF camera (glTF 2.0, 5.12-5.14) and its node's matrix: the
    inverse of the view matrix (camera to world), column-major. gluPerspective's fovy is
    ``yfov``; glOrtho's half extents are ``xmag`` and ``ymag``."""
    projection = state["projection"]
    width, height = state["image"]
    if "frustum" in projection:
        _, right, _, top, near, far = projection["frustum"]
        camera = {"type": "perspective", "perspective": {
            "yfov": 2.0 * math.atan2(top, near), "aspectRatio": width / height,
            "znear": near, "zfar": far}}
    else:
        _, right, _, top, near, far = projection["ortho"]
        camera = {"type": "orthographic", "orthographic": {
            "xmag": right, "ymag": top, "znear": near, "zfar": far}}
    return camera, _column_major(np.linalg.inv(np.asarray(state["view"]["matrix"])))


def gltf_light(light: dict[str, Any]) -> tuple[dict[str, Any], list[float], list[str]]:
    """One glLight as a KHR_lights_punctual light, its node's matrix, and what of it glTF
    cannot express.

    glTF's lights are physical: a Lambert surface reflects ``albedo / pi`` of the light's
    ``color x intensity`` (glTF 2.0, appendix B.3.5), where GL's reflects ``d_cm x d_cl``
    (OpenGL 2.1, 2.14.1), so ``color x intensity = pi x d_cl``: ``color`` is the diffuse
    colour scaled to a largest channel of 1. Point and spot lights fall off as ``1 / d^2``,
    which is GL's attenuation only where ``k_c = k_l = 0``; elsewhere the intensity matches
    GL's at distance 1 (``1 / (k_c + k_l + k_q)``). GL's spot cone is hard-edged and
    weighted by ``(s.d)^e``; glTF's blends from ``innerConeAngle`` to ``outerConeAngle``,
    so the inner cone is the outer one less 1e-4 rad (0.006 degrees)."""
    i = light["index"]
    position = np.asarray(light["world_space"]["position"], dtype=np.float64)
    diffuse = np.asarray(light["diffuse"][:3], dtype=np.float64)
    brightest = float(diffuse.max())
    entry: dict[str, Any] = {"name": f"GL_LIGHT{i}",
                             "color": _floats(diffuse / brightest) if brightest > 0 else [1.0] * 3,
                             "intensity": math.pi * max(brightest, 0.0)}
    lost = []
    if any(light["ambient"][:3]):
        lost.append(f"light {i} ambient: glTF has no ambient term")
    if position[3] == 0.0:
        entry["type"] = "directional"
        length = float(np.linalg.norm(position[:3]))
        if length == 0.0:        # GL's direction (0, 0, 0): n.l = 0, nothing but the ambient
            entry["intensity"] = 0.0
            lost.append(f"light {i} direction (0, 0, 0): it lights nothing but its ambient term "
                        "(written with intensity 0)")
            return entry, _column_major(np.eye(4)), lost
        matrix = _facing(position[:3] / length, np.zeros(3))
        return entry, _column_major(matrix), lost
    k = (light["constant_attenuation"], light["linear_attenuation"],
         light["quadratic_attenuation"])
    entry["intensity"] /= sum(k)
    if k[0] or k[1]:
        lost.append(f"light {i} attenuation {k[0]:g}, {k[1]:g}, {k[2]:g}: glTF's falls off as "
                    "1/d^2 (the intensity is GL's at distance 1; three.js: decay 0 for 1, 0, 0)")
    origin = position[:3] / position[3]
    if light["spot_cutoff"] == 180.0:
        entry["type"] = "point"
        return entry, _column_major(_facing(np.array([0.0, 0.0, 1.0]), origin)), lost
    outer = math.radians(light["spot_cutoff"])
    entry["type"] = "spot"
    entry["spot"] = {"innerConeAngle": max(outer - 1e-4, 0.0), "outerConeAngle": outer}
    if light["spot_exponent"]:
        lost.append(f"light {i} spot exponent {light['spot_exponent']:g}: glTF's cone has "
                    "no (s.d)^e falloff")
    direction = np.asarray(light["world_space"]["spot_direction"], dtype=np.float64)
    return entry, _column_major(_facing(-direction / np.linalg.norm(direction), origin)), lost


def gltf_not_expressible(state: dict[str, Any], back_slots: set[int]) -> list[str]:
    """What of the scene's lighting glTF 2.0's metallic-roughness materials and
    KHR_lights_punctual cannot say (the state is under ``extras.refshade`` for those who
    draw it anyway)."""
    lost = []
    model = state["light_model"]
    materials = state["materials"]
    if any(model["ambient"][:3]) and any(any(m[side]["ambient"][:3]) for m in materials
                                         for side in ("front", "back")):
        lost.append("global ambient light (glLightModel GL_LIGHT_MODEL_AMBIENT): glTF has no "
                    "ambient term (three.js: add a_cs x a_cm to the emissive colour)")
    if any(any(m["front"]["specular"][:3]) for m in materials) and any(
            any(light["specular"][:3]) for light in state["lights"]):
        lost.append(f"specular highlights ({state['specular_model']}'s, GL_SHININESS): the "
                    "metallic-roughness BRDF has no such lobe (the GL values are under extras)")
    if model["two_side"] and any(m["front"] != m["back"] for m in materials):
        lost.append("back materials: glTF's doubleSided lights a back face with the front "
                    "material")
    if state["cull"] == "front":
        lost.append("cull front: glTF culls back faces or none")
    if not model["two_side"] and state["cull"] == "none" and back_slots:
        lost.append("one-sided lighting of visible back faces: GL lights them with the front "
                    "normal, glTF's doubleSided reverses it")
    if any(m["color_material"] is not None and m["color_material"]["mode"] != "ambient_and_diffuse"
           for m in materials):
        lost.append("glColorMaterial other than ambient and diffuse: COLOR_0 multiplies the "
                    "base colour only")
    return lost


def gltf(state: dict[str, Any], arrays: dict[str, np.ndarray], buffer_name: str,
         back_slots: set[int]) -> tuple[dict[str, Any], bytes]:
    """glTF 2.0 (Khronos, sections 3.6-3.7): one primitive per material slot, its triangles
    in drawing order, positions / normals / COLOR_0 shared; the camera (:func:`gltf_camera`)
    and the lights (KHR_lights_punctual, :func:`gltf_light`) as nodes; each material's
    diffuse as its base colour and its emission as ``emissiveFactor``; refshade's GL state
    under ``extras``, and what glTF cannot say of it in ``extras.not_expressible``.

    ``back_slots``: the material slots whose back faces the image shows (:func:`back_facing_slots`).
    A material is ``doubleSided`` where GL draws its back faces: not culled, and shown or
    lit two-sided. Returns the document and its binary buffer."""
    blobs: list[bytes] = []
    views: list[dict[str, Any]] = []
    accessors: list[dict[str, Any]] = []

    def add(data: np.ndarray, component: int, kind: str, target: int, bounds: bool = False) -> int:
        offset = sum(len(b) for b in blobs)
        raw = data.tobytes()
        blobs.append(raw + b"\0" * (-len(raw) % 4))
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(raw), "target": target})
        accessor = {"bufferView": len(views) - 1, "componentType": component,
                    "count": len(data), "type": kind}
        if bounds:
            accessor["min"] = _floats(data.min(axis=0)) if len(data) else [0.0] * 3
            accessor["max"] = _floats(data.max(axis=0)) if len(data) else [0.0] * 3
        accessors.append(accessor)
        return len(accessors) - 1

    normals, filled = unit_normals(arrays["positions"], arrays["normals"], arrays["faces"])
    attributes = {"POSITION": add(arrays["positions"], 5126, "VEC3", 34962, bounds=True),
                  "NORMAL": add(normals, 5126, "VEC3", 34962)}
    if "colors" in arrays:
        attributes["COLOR_0"] = add(arrays["colors"], 5126, "VEC4", 34962)
    primitives = []
    ids = arrays["materials"].ravel()
    for slot in range(len(state["materials"])):
        faces = arrays["faces"][ids == slot]
        if len(faces):
            primitives.append({"attributes": attributes, "mode": 4, "material": slot,
                               "indices": add(faces.ravel(), 5125, "SCALAR", 34963)})
    two_side, culled = state["light_model"]["two_side"], state["cull"] == "back"
    materials = [{"name": f"material {m}",
                  "pbrMetallicRoughness": {"baseColorFactor": material["front"]["diffuse"],
                                           "metallicFactor": 0.0, "roughnessFactor": 1.0},
                  "emissiveFactor": [min(max(v, 0.0), 1.0)
                                     for v in material["front"]["emission"][:3]],
                  "doubleSided": bool(not culled and (two_side or m in back_slots)),
                  "extras": {"refshade": material}} for m, material in enumerate(state["materials"])]
    camera, camera_matrix = gltf_camera(state)
    nodes: list[dict[str, Any]] = [{"mesh": 0, "name": "scene"},
                                   {"camera": 0, "name": "camera", "matrix": camera_matrix}]
    lights: list[dict[str, Any]] = []
    lost: list[str] = []
    for light in state["lights"]:
        entry, matrix, missing = gltf_light(light)
        node: dict[str, Any] = {"name": entry["name"],
                                "extensions": {"KHR_lights_punctual": {"light": len(lights)}}}
        if matrix != _column_major(np.eye(4)):     # the identity is the default (5.25)
            node["matrix"] = matrix
        nodes.append(node)
        lights.append(entry)
        lost += missing
    lost += gltf_not_expressible(state, back_slots)
    if filled:
        lost.append(f"{filled} vertices without a normal (zero: GL lights them with emission "
                    "and ambient only): glTF's normals are unit vectors (3.7.2.1), so theirs is "
                    "their first face's (mesh.bin keeps the zeros)")
    lost += [f"emission {v:g} above 1 in material {m}" for m, material in
             enumerate(state["materials"]) for v in material["front"]["emission"][:3] if v > 1]
    blob = b"".join(blobs)
    document: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "refshade"},
        "scene": 0, "scenes": [{"nodes": list(range(len(nodes)))}], "nodes": nodes,
        "meshes": [{"primitives": primitives, "name": "scene"}],
        "cameras": [camera], "materials": materials,
        "buffers": [{"byteLength": len(blob), "uri": buffer_name}],
        "bufferViews": views, "accessors": accessors,
        "extras": {"refshade": {k: v for k, v in state.items() if k != "materials"},
                   "not_expressible": lost}}
    if lights:
        document["extensionsUsed"] = ["KHR_lights_punctual"]
        document["extensions"] = {"KHR_lights_punctual": {"lights": lights}}
    if not primitives:
        document["meshes"] = []
        nodes[0] = {"name": "scene"}
    return document, blob


def back_facing_slots(scene: Scene) -> set[int]:
    """The material slots whose back faces the image shows (none when GL culls them): one
    rasterisation at the image's samples."""
    if scene.shading.cull == "back":
        return set()
    from .._pipeline import rasterize_scene

    ss = scene.shading.supersample
    data, fragments = rasterize_scene(scene, scene.image.width * ss, scene.image.height * ss)
    return {int(m) for m in np.unique(data.material_ids[fragments.face[~fragments.front]])}


README = """\
refshade export ({format}): the scene {name!r}{overrides}, for your own renderer.

  gl.txt            the fixed-function GL state, one call per line, in the order a GL
                    program makes them (viewport, glFrustum/glOrtho, the view matrix
                    column-major for glLoadMatrixf, glLightModel, each light's glLightfv
                    values to pass after loading the view, each material's glMaterialfv
                    front and back and its glColorMaterial, then the mesh)
  scene.json        the same as JSON, with the eye-space values GL stores and what fixed
                    function cannot express ("not_expressible")
  mesh.bin          the triangles as refshade draws them, in world coordinates (modelview
                    = view): float32 positions (V x 3), normals (V x 3), colors (V x 4, only
                    if mesh.json says so), uint32 faces (F x 3, counter-clockwise front),
                    uint32 material slot per face (F); little-endian, one after another
  mesh.json         the byte offset and shape of each array in mesh.bin
  scene.gltf        the same mesh as glTF 2.0 (scene.glb.bin), one primitive per material,
                    refshade's GL state under "extras"
  reference.png     refshade's image, 16-bit, linear values (as GL's framebuffer holds them)
  reference.exr     the same, 32-bit float
  matrices.json     view, projection, model and normal matrices, eye-space lights
  vertices.npy      the lit colour of every vertex (V x 2 x 3: front, back), as GL's
  vertices.bin      per-vertex lighting gives it before rasterisation (float32 in .bin); the
                    back colour is the back material's with the normal reversed under
                    two-sided lighting, else the front colour (what a back face shows)

Check your render (row 0 at the top, linear 8-bit values unless you pass --encoding srgb):

  refshade check {scene} YOUR.png{flags}
  refshade check {scene} --vertices YOUR-VERTICES.bin{flags}
"""


def export(scene: Any, folder: str | Path, *, force: bool = False, source: str | None = None,
           **overrides: Any) -> list[Path]:
    """Write the export folder of ``scene`` (a Scene, a scene file's path or a dict) with the
    render overrides of :func:`refshade.render` (``method``, ``specular``, ``flat``,
    ``supersample``, ``width``, ``height``): the files of the module docstring, published
    all or nothing into ``folder`` (new, empty, or one refshade wrote:
    :mod:`refshade.tools.outputs`). Returns the paths written."""
    from .outputs import building

    folder = Path(folder)
    with building(folder, "export", force=force) as tmp:
        _write_export(scene, tmp, source, overrides)
    return [folder / name for name in FILES]


def _write_export(scene: Any, tmp: Path, source: str | None, overrides: dict[str, Any]) -> None:
    """The export's files (:data:`FILES`) written into the staging folder ``tmp``."""
    from .._pipeline import render
    from ..image import save_image
    from .outputs import json_text

    given = {k: v for k, v in overrides.items() if v is not None}
    scene = with_overrides(as_scene(scene), **given)
    meshes = tessellate(scene)
    state = gl_state(scene, meshes)
    arrays = mesh_arrays(meshes)
    header = mesh_header(arrays)
    lit = lit_vertices(scene)
    image = render(scene)
    document, blob = gltf(state, arrays, "scene.glb.bin", back_facing_slots(scene))
    shown = source or scene.source
    flags = "".join(f" --{'size' if k in ('width', 'height') else k} {v}" for k, v in given.items()
                    if k not in ("width", "height"))
    if "width" in given or "height" in given:
        flags += f" --size {scene.image.width}x{scene.image.height}"
    readme = README.format(format=FORMAT, name=scene.name or Path(shown).stem,
                           overrides=f" (overrides:{flags})" if flags else "",
                           scene=shown, flags=flags)
    (tmp / "README.txt").write_text(readme)
    (tmp / "gl.txt").write_text(gl_calls(state, header))
    (tmp / "scene.json").write_text(json_text({"written_by": "refshade", "format": FORMAT,
                                               "scene": shown, "overrides": given, **state}))
    with open(tmp / "mesh.bin", "wb") as f:
        for name, _, _ in MESH_ARRAYS:
            if name in arrays:
                f.write(arrays[name].tobytes())
    (tmp / "mesh.json").write_text(json_text(header))
    (tmp / "scene.gltf").write_text(json.dumps(document, indent=1, allow_nan=False) + "\n")
    (tmp / "scene.glb.bin").write_bytes(blob)
    save_image(image, tmp / "reference.png", bits=16)
    save_image(image, tmp / "reference.exr")
    (tmp / "matrices.json").write_text(json_text({"written_by": "refshade", **matrices(scene)}))
    np.save(tmp / "vertices.npy", lit)
    (tmp / "vertices.bin").write_bytes(np.ascontiguousarray(lit, dtype="<f4").tobytes())


SUITE_GROUPS = ("check", "opengl", "stiff")
"""The catalogue's folders under the repository's ``scenes/`` that ``suite export`` takes."""


def catalogue() -> list[Path]:
    """The catalogue's scene files (:data:`SUITE_GROUPS`), or [] where refshade runs without
    its repository's ``scenes/`` folder (an installed wheel)."""
    root = Path(__file__).resolve().parents[2] / "scenes"
    return [p for group in SUITE_GROUPS for p in sorted((root / group).glob("*.toml"))
            if p.is_file()]


def fixed_function(scene: Scene) -> dict[str, Any] | None:
    """The overrides that make ``scene`` drawable by fixed-function OpenGL 2.1 as refshade
    draws it: per-pixel and ray-traced methods lit per vertex (Gouraud), the lecture's
    centroid flat shading as GL_FLAT's last vertex, Blinn's highlight (GL's n.h); None where
    no override can (colour-index lighting, a shininess over GL's 128)."""
    shading = scene.shading
    if shading.color_mode == "index" or _steepest(tessellate(scene)) > GL_MAX_SHININESS:
        return None
    out: dict[str, Any] = {}
    if shading.method in ("phong", "exact"):
        out["method"] = "gouraud"
    if shading.method == "flat" and shading.flat == "polygon":
        out["flat"] = "provoking"
    if shading.specular == "phong":
        out["specular"] = "blinn"
    return out


SUITE_README = """\
refshade conformance suite ({format}): {count} cases{mode}.

Each folder NAME/ is a `refshade export` of one scene (NAME/README.txt says what each
file is). Draw each into renders/NAME.png (8-bit, linear values, row 0 at the top), then:

  refshade check --manifest {folder}/cases.toml --junit out.xml

{left_out}"""


def export_suite(folder: str | Path, scenes: list[Path] | None = None, *, fixed: bool = False,
                 force: bool = False, allow_outside_paths: bool = False,
                 **overrides: Any) -> Path:
    """Export every scene (the catalogue when none is given) into ``folder/NAME/`` and write
    ``folder/cases.toml``, a manifest whose images are ``renders/NAME.png``; ``fixed``
    applies :func:`fixed_function` to each scene (scenes it cannot express are left out, and
    said so in ``README.txt``). Returns the manifest's path."""
    from ..scenefile import load_scene
    from .outputs import OutputError, building, unique_names

    paths = [Path(p) for p in scenes] if scenes else catalogue()
    if not paths:
        raise OutputError("suite export: the catalogue's scenes are not here (an installed "
                          "refshade has no scenes/ folder); give scene files")
    loaded = [load_scene(p, allow_outside_paths=allow_outside_paths) for p in paths]
    given = {k: v for k, v in overrides.items() if v is not None}
    cases, left_out = [], []
    for path, scene in zip(paths, loaded):
        extra = fixed_function(scene) if fixed else {}
        if extra is None:
            why = "; ".join(r for r in not_expressible(scene) if not r.startswith(
                ("method", "flat", "specular")))
            left_out.append(f"{path}: {why}")
            continue
        cases.append((path, scene, extra | given))
    seen: dict[Path, Path] = {}
    for path, _, _ in cases:
        if path.resolve() in seen:
            raise OutputError(f"suite export: {path}: given twice (as {seen[path.resolve()]})")
        seen[path.resolve()] = path
    # the case's name is its folder and file ("check-die"); scenes of one name from two
    # folders are told apart by their paths
    names = unique_names((f"{p.parent.name}-{p.stem}" for p, _, _ in cases),
                         reserved=("renders", "cases.toml", "README.txt"),
                         identities=(str(p.resolve()) for p, _, _ in cases))
    folder = Path(folder)
    renders = folder / "renders"
    if os.path.lexists(renders) and (renders.is_symlink() or not renders.is_dir()):
        raise OutputError(f"{renders}: is not a folder; the suite's renders go there (move it)")
    # every case is staged before any is published (the cases, then the suite's own files):
    # a refused or failed case leaves the suite as it was
    with building(folder, "suite", force=force) as tmp, contextlib.ExitStack() as cases_staged:
        lines = ["# written by refshade suite export: one case per exported scene;",
                 "# draw each into renders/NAME.png, then refshade check --manifest cases.toml", ""]
        for name, (path, scene, extra) in zip(names, cases):
            staged = cases_staged.enter_context(building(folder / name, "export", force=force))
            _write_export(scene, staged, str(path.resolve()), extra)
            lines += ["[[case]]", f"name = {json.dumps(name)}",
                      f"scene = {json.dumps(str(path.resolve()))}",
                      f"image = {json.dumps(f'renders/{name}.png')}"]
            lines += [f"{k} = {json.dumps(v)}" for k, v in extra.items()
                      if k in ("method", "specular", "flat", "supersample")]
            lines.append("")
        (tmp / "cases.toml").write_text("\n".join(lines))
        (tmp / "README.txt").write_text(SUITE_README.format(
            format=FORMAT, count=len(cases), folder=folder,
            mode=" as fixed-function OpenGL draws them (--fixed-function)" if fixed else "",
            left_out="".join(f"left out: {line}\n" for line in left_out)))
    renders.mkdir(exist_ok=True)
    return folder / "cases.toml"
