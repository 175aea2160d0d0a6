"""Mesh files written from arrays, for the readers' tests: OBJ + MTL text and glTF JSON.

The model of the catalogue scene ``scenes/opengl/obj-materials.toml`` is built here:
a UV sphere whose upper half is one material and lower half another, all in smoothing
group 1 except the south polar cap (``s off``, facets), and a box whose corners carry
``vn`` normals (one per face). Coordinates are rounded to float32 so that the OBJ text
and the glTF's float32 buffers hold the same numbers.
"""

import base64
import json
from dataclasses import dataclass, field

import numpy as np

MATERIALS = {
    "red": {"Ka": (0.25, 0.05, 0.05), "Kd": (0.8, 0.15, 0.1), "Ks": (0.6, 0.6, 0.6), "Ns": 40,
            "illum": 2},
    "blue": {"Ka": (0.05, 0.05, 0.25), "Kd": (0.1, 0.25, 0.8), "Ks": (0.0, 0.0, 0.0), "Ns": 0,
             "illum": 1},
}


@dataclass
class Part:
    """Polygons over shared positions, one material and one normal rule each."""

    faces: list[list[int]]
    material: str
    smoothing: int = 0                      # 0: facets; n > 0: OBJ smoothing group n
    normals: np.ndarray | None = None       # one vn per face (every corner of it)


@dataclass
class Model:
    positions: np.ndarray
    parts: list[Part] = field(default_factory=list)


def f32(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float32).astype(np.float64)


def two_material_model() -> Model:
    segments, rings, radius, centre = 12, 8, 0.8, np.array([-0.9, 0.0, 0.0])
    theta = np.linspace(0, np.pi, rings + 1)
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    sphere = [centre + radius * np.array([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)])
              for t in theta for p in phi]
    index = lambda r, s: r * segments + s % segments  # noqa: E731
    upper, lower, cap = [], [], []
    for r in range(rings):
        for s in range(segments):
            quad = [index(r, s), index(r + 1, s), index(r + 1, s + 1), index(r, s + 1)]
            (upper if r < rings // 2 else cap if r == rings - 1 else lower).append(quad)
    box_centre, h = np.array([0.9, 0.0, 0.0]), 0.55
    corners = [box_centre + h * np.array([x, y, z]) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    base = len(sphere)
    box_faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    box_normals = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]],
                           dtype=np.float64)
    return Model(positions=f32(sphere + corners), parts=[
        Part(upper, "red", smoothing=1), Part(lower, "blue", smoothing=1), Part(cap, "blue"),
        Part([[base + i for i in f] for f in box_faces], "red", normals=box_normals)])


def number(x: float) -> str:
    return repr(float(x))


def write_obj(model: Model, folder, stem: str = "two-materials", materials=MATERIALS) -> None:
    """``stem.obj`` and ``stem.mtl`` (``materials``: name -> Ka, Kd, Ks, Ns, illum) in ``folder``."""
    lines = [f"# refshade test model: {stem}", f"mtllib {stem}.mtl"]
    lines += ["v " + " ".join(map(number, p)) for p in model.positions]
    vn_base = 1
    for part in model.parts:
        lines.append(f"usemtl {part.material}")
        lines.append(f"s {part.smoothing}" if part.smoothing else "s off")
        if part.normals is not None:
            lines += ["vn " + " ".join(map(number, n)) for n in part.normals]
            for k, face in enumerate(part.faces):
                lines.append("f " + " ".join(f"{v + 1}//{vn_base + k}" for v in face))
            vn_base += len(part.normals)
        else:
            lines += ["f " + " ".join(str(v + 1) for v in face) for face in part.faces]
    (folder / f"{stem}.obj").write_text("\n".join(lines) + "\n")
    mtl = []
    for name, m in materials.items():
        mtl.append(f"newmtl {name}")
        mtl += [f"{k} " + " ".join(map(number, m[k])) for k in ("Ka", "Kd", "Ks")]
        mtl += [f"Ns {m['Ns']}", f"illum {m['illum']}"]
    (folder / f"{stem}.mtl").write_text("\n".join(mtl) + "\n")


def fan(face: list[int]) -> list[list[int]]:
    return [[face[0], face[i], face[i + 1]] for i in range(1, len(face) - 1)]


def smooth_normals(model: Model) -> dict[int, np.ndarray]:
    """Per smoothing group, the angle-weighted vertex normals of its triangles (the OBJ rule)."""
    from refshade import vertex_normals

    out = {}
    for group in {p.smoothing for p in model.parts if p.smoothing}:
        triangles = [t for p in model.parts if p.smoothing == group for f in p.faces for t in fan(f)]
        out[group] = vertex_normals(model.positions, np.array(triangles))
    return out


def gltf_primitives(model: Model) -> list[dict]:
    """One primitive per part: unshared positions, NORMAL as the OBJ rules give them."""
    smooth = smooth_normals(model)
    primitives = []
    for part in model.parts:
        triangles = np.array([t for f in part.faces for t in fan(f)])
        positions = model.positions[triangles.ravel()]
        if part.normals is not None:
            counts = [len(f) - 2 for f in part.faces]
            normals = np.repeat(np.repeat(part.normals, counts, axis=0), 3, axis=0)
        elif part.smoothing:
            normals = smooth[part.smoothing][triangles.ravel()]
        else:
            normals = None                                  # glTF: flat normals
        primitives.append({"positions": positions, "normals": normals,
                           "indices": np.arange(len(positions)), "material": part.material})
    return primitives


def write_gltf(path, primitives: list[dict], materials: dict[str, dict], nodes=None,
               extra: dict | None = None) -> None:
    """A .gltf with one embedded base64 buffer: each primitive ``positions`` (N, 3),
    optional ``normals``, ``colors`` (N, 3 or 4), ``indices``, ``material`` (a key of
    ``materials``, whose value is the glTF material object) and ``mode``. ``nodes``
    defaults to one node holding the mesh."""
    blob = bytearray()
    accessors, views = [], []

    def add(array: np.ndarray, component: int, kind: str, target: int) -> int:
        data = np.ascontiguousarray(array, dtype=np.float32 if component == 5126 else np.uint32)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": data.nbytes,
                      "target": target})
        blob.extend(data.tobytes())
        accessor = {"bufferView": len(views) - 1, "componentType": component,
                    "count": len(data), "type": kind}
        if kind == "VEC3" and component == 5126:
            accessor.update(min=data.min(0).tolist(), max=data.max(0).tolist())
        accessors.append(accessor)
        return len(accessors) - 1

    names = list(materials)
    gltf_primitives = []
    for p in primitives:
        attributes = {"POSITION": add(p["positions"], 5126, "VEC3", 34962)}
        if p.get("normals") is not None:
            attributes["NORMAL"] = add(p["normals"], 5126, "VEC3", 34962)
        if p.get("colors") is not None:
            c = np.asarray(p["colors"])
            attributes["COLOR_0"] = add(c, 5126, "VEC4" if c.shape[1] == 4 else "VEC3", 34962)
        primitive = {"attributes": attributes, "indices": add(p["indices"], 5125, "SCALAR", 34963)}
        if p.get("material") is not None:
            primitive["material"] = names.index(p["material"])
        if "mode" in p:
            primitive["mode"] = p["mode"]
        gltf_primitives.append(primitive)
    document = {
        "asset": {"version": "2.0", "generator": "refshade tests"},
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": nodes or [{"mesh": 0}],
        "meshes": [{"primitives": gltf_primitives}],
        "materials": [materials[n] for n in names],
        "accessors": accessors, "bufferViews": views,
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        **(extra or {}),
    }
    path.write_text(json.dumps(document))


def gltf_materials_of_mtl() -> dict[str, dict]:
    """The glTF materials that map exactly onto :data:`MATERIALS` where the mapping is
    exact (base colour = Kd; ambient = Kd too in refshade's glTF mapping, no specular)."""
    return {name: {"pbrMetallicRoughness": {"baseColorFactor": [*m["Kd"], 1.0]}}
            for name, m in MATERIALS.items()}


CATALOGUE_NODES = [
    {"name": "turn", "rotation": [0.0, 0.21643961, 0.0, 0.97629601], "children": [1]},   # 25 deg about y
    {"name": "model", "translation": [0.0, 0.0, 0.0], "scale": [1.0, 1.0, 1.0], "mesh": 0},
]
"""The glTF catalogue model's node hierarchy: the same turn as the OBJ scene's rotate."""


def write_catalogue_gltf(path) -> None:
    """The two-material model as glTF with :data:`CATALOGUE_NODES` (glTF materials carry no
    specular: the scene object's material gives it)."""
    write_gltf(path, gltf_primitives(two_material_model()), gltf_materials_of_mtl(),
               nodes=CATALOGUE_NODES)
