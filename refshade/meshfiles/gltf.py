"""glTF 2.0 (``.gltf`` with its buffers, or ``.glb``): triangles, node transforms and
materials, mapped onto the lecture's model.

References: Khronos, *glTF 2.0 Specification* (2021): 3.5 "Scenes" / 3.5.3 "Transformations"
(a node's matrix, or T * R * S from translation, rotation quaternion and scale; a
child's transform follows its parent's), 3.6 "Binary data storage" (buffers, buffer
views, accessors, normalised integers), 3.7.2 "Meshes" (primitive modes; "when normals
are not specified, client implementations MUST calculate flat normals"; a transform
with a negative determinant reverses the winding), 3.9 "Materials" (baseColorFactor,
emissiveFactor; COLOR_0 multiplies the base colour), and the extensions
``KHR_materials_unlit`` and ``KHR_materials_emissive_strength``.

The mapping (written out in ``docs/scene-format.md``): diffuse = ambient = baseColorFactor
(times COLOR_0 per vertex, through glColorMaterial(AMBIENT_AND_DIFFUSE)), emission =
emissiveFactor (times emissiveStrength); specular and shininess stay the scene object's
(metallic-roughness has no counterpart in the classic model: the gap is stated, the
factors are reported unused). ``KHR_materials_unlit`` is exact: emission = base colour,
nothing lit. Textures, alpha modes, cameras, lights, animation and skins are reported
unused; an extension the file *requires* and refshade cannot read is an error.
"""

from __future__ import annotations

import base64
import binascii
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import MAX_MAGNITUDE
from .._paths import InputRefused, read_bytes, regular_file_error, resolve
from .._warnings import Unused, excerpt, printable
from ..lighting import normalize
from ..material import ColorMaterial
from ..transforms import normal_matrix
from ._common import MeshFile, MeshFileError

COMPONENTS: dict[Any, Any] = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
              5126: np.float32}
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
SUPPORTED_EXTENSIONS = ("KHR_materials_unlit", "KHR_materials_emissive_strength")
NODE_EXTENSIONS = ("KHR_lights_punctual",)
"""Extensions whose use is reported where a node uses them (a file that declares lights
but places none has nothing unused)."""
TEXTURES = ("baseColorTexture", "metallicRoughnessTexture")
MATERIAL_TEXTURES = ("normalTexture", "occlusionTexture", "emissiveTexture")
UNUSED_TOP_LEVEL = {"cameras": "cameras (the scene file's camera is used)",
                    "animations": "animations", "skins": "skins"}


MAX_COUNT = 1 << 31
"""The most elements an accessor may declare (glTF's indices are 32-bit)."""


def _int(value: Any, where: str, lo: int = 0, hi: int = MAX_COUNT) -> int:
    """A JSON integer in [lo, hi] (glTF 2.0's schema: indices, counts and offsets are
    integers >= 0), else :class:`MeshFileError` naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise MeshFileError(f"{where}: must be an integer in [{lo}, {hi}], got "
                            f"'{excerpt(json.dumps(value) if _plain(value) else type(value).__name__)}'")
    return value


def _plain(value: Any) -> bool:
    return isinstance(value, (int, float, str, bool)) or value is None


def _numbers(value: Any, where: str, count: int) -> list[float]:
    """``count`` finite JSON numbers."""
    if not isinstance(value, list) or len(value) != count or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) <= MAX_MAGNITUDE
            for v in value):
        raise MeshFileError(f"{where}: must be an array of {count} finite numbers")
    return [float(v) for v in value]


def _object(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise MeshFileError(f"{where}: must be a JSON object")
    return value


def _list(value: Any, where: str) -> list[Any]:
    if not isinstance(value, list):
        raise MeshFileError(f"{where}: must be a JSON array")
    return value


class _Document:
    """The JSON and the binary buffers of a glTF file, with key paths for messages.

    ``root``: where buffer URIs must resolve (:func:`refshade._paths.resolve`)."""

    def __init__(self, path: Path, root: Path | None = None):
        from .._memory import memory_limit_bytes

        self.path, self.root = path, root
        self.limit = memory_limit_bytes()
        binary = None
        try:
            raw = read_bytes(path, self.limit / 4, "mesh file under the memory limit")
        except InputRefused as exc:
            raise MeshFileError(f"{path}: cannot read: {exc}") from None
        if path.suffix.lower() == ".glb":
            raw, binary = self._chunks(raw)
        try:
            self.json: dict[str, Any] = json.loads(raw)
        except (ValueError, UnicodeDecodeError) as exc:
            raise MeshFileError(f"{path}: not glTF JSON: {excerpt(str(exc))}") from None
        except RecursionError:
            raise MeshFileError(f"{path}: not glTF JSON: nested too deeply") from None
        if not isinstance(self.json, dict):
            raise MeshFileError(f"{path}: not glTF JSON: the top level is not an object")
        asset = self.json.get("asset", {})
        version = str(asset.get("version", "")) if isinstance(asset, dict) else ""
        if not version.startswith("2."):
            raise MeshFileError(f"{path}: asset.version: refshade reads glTF 2.x, got "
                                f"'{excerpt(version)}'")
        for kind in ("buffers", "bufferViews", "accessors", "meshes", "nodes", "materials", "scenes"):
            _list(self.json.get(kind, []), f"{path}: {kind}")
        self.binary = binary
        self.buffers: dict[int, bytes] = {}
        self.files: dict[Path, bytes] = {}

    def buffer_file(self, index: int, uri: Any) -> Path:
        """Where a buffer's URI points, checked (:func:`refshade._paths.resolve`)."""
        where = f"{self.path}: buffers[{index}].uri"
        if not isinstance(uri, str):
            raise MeshFileError(f"{where}: must be a string")
        try:
            return resolve(self.path.parent, uri, self.root, uri=True)
        except InputRefused as exc:
            raise MeshFileError(f"{where}: '{excerpt(uri)}': {exc}") from None

    def _chunks(self, raw: bytes) -> tuple[bytes, bytes | None]:
        """The JSON and BIN chunks of a GLB container (spec 4.4)."""
        if len(raw) < 20 or raw[:4] != b"glTF":
            raise MeshFileError(f"{self.path}: not a GLB file (no glTF magic)")
        offset, json_chunk, binary = 12, None, None
        while offset + 8 <= len(raw):
            length, kind = struct.unpack("<II", raw[offset:offset + 8])
            data = raw[offset + 8:offset + 8 + length]
            if kind == 0x4E4F534A and json_chunk is None:
                json_chunk = data
            elif kind == 0x004E4942 and binary is None:
                binary = data
            offset += 8 + length + (-length % 4)
        if json_chunk is None:
            raise MeshFileError(f"{self.path}: GLB has no JSON chunk")
        return json_chunk, binary

    def item(self, kind: str, index: Any, key: str) -> dict[str, Any]:
        items = self.json.get(kind, [])
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(items):
            shown = index if isinstance(index, int) else excerpt(json.dumps(index)) \
                if _plain(index) else type(index).__name__
            raise MeshFileError(f"{self.path}: {key}: no {kind}[{shown}]")
        return _object(items[index], f"{self.path}: {kind}[{index}]")

    def buffer(self, index: Any, key: str) -> bytes:
        if index not in self.buffers:
            buffer = self.item("buffers", index, key)
            uri = buffer.get("uri")
            if uri is None:
                if self.binary is None:
                    raise MeshFileError(f"{self.path}: buffers[{index}]: no uri and no GLB BIN chunk")
                data = self.binary
            elif uri.startswith("data:"):
                try:
                    data = base64.b64decode(uri.split(",", 1)[1], validate=True)
                except (IndexError, binascii.Error):
                    raise MeshFileError(f"{self.path}: buffers[{index}].uri: not base64 data") from None
            elif not isinstance(uri, str):
                raise MeshFileError(f"{self.path}: buffers[{index}].uri: must be a string")
            else:
                file = self.buffer_file(index, uri)
                if file not in self.files:             # each file read once
                    try:
                        self.files[file] = read_bytes(file, self.limit / 4,
                                                      "buffer under the memory limit")
                    except InputRefused as exc:
                        raise MeshFileError(f"{self.path}: buffers[{index}].uri: cannot read "
                                            f"'{excerpt(uri)}': {exc}") from None
                data = self.files[file]
            length = _int(buffer.get("byteLength", 0), f"{self.path}: buffers[{index}].byteLength",
                          hi=1 << 62)
            if len(data) < length:
                raise MeshFileError(f"{self.path}: buffers[{index}]: {len(data)} bytes, byteLength "
                                    f"says {buffer.get('byteLength')}")
            self.buffers[index] = data
        return self.buffers[index]

    def accessor(self, index: Any, key: str) -> np.ndarray:
        """An accessor's elements as float64 (normalised integers mapped to [0, 1] or
        [-1, 1], spec 3.11) or int64 indices, shape (count, width)."""
        accessor = self.item("accessors", index, key)
        where = f"{self.path}: accessors[{index}]"
        if "sparse" in accessor:
            raise MeshFileError(f"{where}: sparse accessors are not supported")
        component = accessor.get("componentType")
        dtype: Any = COMPONENTS.get(component) if isinstance(component, int) else None
        kind = accessor.get("type")
        width = WIDTHS.get(kind) if isinstance(kind, str) else None
        if dtype is None or width is None:
            raise MeshFileError(f"{where}: componentType or type is not valid glTF")
        count = _int(accessor.get("count"), f"{where}.count")
        if "bufferView" not in accessor:
            if count * width * 8 > self.limit:        # zeros, as the spec says, but not unbounded
                from .._memory import human_bytes

                raise MeshFileError(f"{where}.count: {count:,} elements would need about "
                                    f"{human_bytes(count * width * 8)}, over the memory limit "
                                    f"of {human_bytes(self.limit)}")
            return np.zeros((count, width))
        view_index = accessor["bufferView"]
        view = self.item("bufferViews", view_index, f"accessors[{index}].bufferView")
        data = self.buffer(view.get("buffer"), f"bufferViews[{view_index}].buffer")
        item = np.dtype(dtype).itemsize * width
        view_key = f"{self.path}: bufferViews[{view_index}]"
        stride = _int(view.get("byteStride", 0), f"{view_key}.byteStride", hi=252) or item
        view_offset = _int(view.get("byteOffset", 0), f"{view_key}.byteOffset", hi=1 << 62)
        view_length = _int(view.get("byteLength", 0), f"{view_key}.byteLength", hi=1 << 62)
        start = view_offset + _int(accessor.get("byteOffset", 0), f"{where}.byteOffset", hi=1 << 62)
        end = start + stride * (count - 1) + item if count else start
        if stride < item:
            raise MeshFileError(f"{view_key}.byteStride: {stride} is less than an element ({item})")
        if end > min(len(data), view_offset + view_length):
            raise MeshFileError(f"{where}: reads past the end of its buffer view")
        raw = np.frombuffer(data, dtype=np.uint8, count=end - start, offset=start) if count else \
            np.zeros(0, np.uint8)
        rows = np.lib.stride_tricks.as_strided(
            np.pad(raw, (0, stride * count - len(raw))) if count else raw,
            shape=(count, item), strides=(stride, 1)) if count else np.zeros((0, item), np.uint8)
        values = np.ascontiguousarray(rows).view(np.dtype(dtype).newbyteorder("<")).reshape(count, width)
        if accessor.get("normalized") and dtype != np.float32:
            info = np.iinfo(dtype)
            return np.maximum(values / info.max, -1.0)
        return values.astype(np.float64 if dtype == np.float32 else np.int64)


def _node_matrix(node: dict[str, Any], where: str) -> np.ndarray:
    """A node's local transform (spec 3.5.3): ``matrix`` (column-major), else T * R * S."""
    if "matrix" in node:
        return np.asarray(_numbers(node["matrix"], f"{where}.matrix", 16)).reshape(4, 4).T
    x, y, z, w = _numbers(node.get("rotation", [0.0, 0.0, 0.0, 1.0]), f"{where}.rotation", 4)
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = rotation * np.asarray(_numbers(node.get("scale", [1.0, 1.0, 1.0]), f"{where}.scale", 3))
    m[:3, 3] = _numbers(node.get("translation", [0.0, 0.0, 0.0]), f"{where}.translation", 3)
    return m


def _triangles(mode: int, count: int, where: str) -> np.ndarray:
    """Vertex indices (T, 3) of a primitive's triangles, in glTF's order (spec 3.7.2.1)."""
    i = np.arange(max(count - 2, 0))
    if mode == 4:
        return np.arange(count - count % 3).reshape(-1, 3)
    if mode == 5:
        return np.stack([i, i + 1 + i % 2, i + 2 - i % 2], axis=1)
    if mode == 6:
        return np.stack([i + 1, i + 2, np.zeros_like(i)], axis=1)
    raise MeshFileError(f"{where}: mode {mode} is not a triangle mode")


RGB = tuple[float, float, float]


GL_MATERIAL_KEYS = ("ambient", "diffuse", "specular", "emission", "shininess")


def _refshade_material(entry: dict[str, Any], key: str) -> dict[str, Any] | None:
    """The glMaterial parameters ``refshade export`` stores under a material's
    ``extras.refshade.front`` (None where there are none): the exact front material, which
    the metallic-roughness fields beside it only preview for other viewers."""
    extras = entry.get("extras")
    stored = extras.get("refshade") if isinstance(extras, dict) else None
    front = stored.get("front") if isinstance(stored, dict) else None
    if front is None:
        return None
    where = f"{key}.extras.refshade.front"
    if not isinstance(front, dict) or set(front) != set(GL_MATERIAL_KEYS):
        raise MeshFileError(f"{where}: expected the keys {', '.join(GL_MATERIAL_KEYS)}")
    fields: dict[str, Any] = {}
    for name in GL_MATERIAL_KEYS:
        value = front[name]
        numbers = [value] if name == "shininess" else value
        if (not isinstance(numbers, list) or len(numbers) not in ((1,) if name == "shininess" else (3, 4))
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                           and abs(v) <= MAX_MAGNITUDE for v in numbers)):
            raise MeshFileError(f"{where}.{name}: expected "
                                f"{'a number' if name == 'shininess' else '3 or 4 numbers'}")
        fields[name] = float(value) if name == "shininess" else tuple(float(v) for v in value)
    return fields


def _material(document: _Document, index: int, unused: Unused) -> tuple[dict[str, Any], RGB]:
    """The fields a glTF material sets over the scene object's material, and its base
    colour (RGB) for vertex colours to multiply."""
    key = f"materials[{index}]"
    entry = document.item("materials", index, key)
    pbr = entry.get("pbrMetallicRoughness", {})
    r, g, b = (float(v) for v in pbr.get("baseColorFactor", (1.0, 1.0, 1.0, 1.0))[:3])
    base: RGB = (r, g, b)
    exact = _refshade_material(entry, key)
    if exact is not None:                 # the export's vertex colours are the colours themselves
        return exact, (1.0, 1.0, 1.0)
    for name in ("metallicFactor", "roughnessFactor"):
        if name in pbr:
            unused.note(f"{name} (metallic-roughness has no counterpart in the classic model)",
                        f"{key}.pbrMetallicRoughness.{name}")
    for name in TEXTURES:
        if name in pbr:
            unused.note("texture maps", f"{key}.pbrMetallicRoughness.{name}")
    for name in MATERIAL_TEXTURES:
        if name in entry:
            unused.note("texture maps", f"{key}.{name}")
    if entry.get("alphaMode", "OPAQUE") != "OPAQUE":
        unused.note("alphaMode (transparency; refshade draws opaque surfaces)", f"{key}.alphaMode")
    if "doubleSided" in entry:
        unused.note("doubleSided (the scene's shading.cull and light_model.two_side decide)",
                    f"{key}.doubleSided")
    extensions = entry.get("extensions", {})
    for name in extensions:
        if name not in SUPPORTED_EXTENSIONS:
            unused.note(f"material extension {name}", f"{key}.extensions.{name}")
    strength = float(extensions.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0))
    er, eg, eb = (float(v) * strength for v in entry.get("emissiveFactor", (0.0, 0.0, 0.0))[:3])
    black = (0.0, 0.0, 0.0, 1.0)
    if "KHR_materials_unlit" in extensions:
        return {"ambient": black, "diffuse": black, "specular": black,
                "emission": (*base, 1.0)}, base
    return {"ambient": (*base, 1.0), "diffuse": (*base, 1.0), "emission": (er, eg, eb, 1.0)}, base


def buffer_files(path: Path, root: Path | None = None) -> list[Path]:
    """The external files a glTF's buffers name (not data: URIs), resolved, each once."""
    document = _Document(path, root)
    found: list[Path] = []
    for index, buffer in enumerate(document.json.get("buffers", [])):
        uri = buffer.get("uri") if isinstance(buffer, dict) else None
        if isinstance(uri, str) and not uri.startswith("data:"):
            file = document.buffer_file(index, uri)
            if file not in found and regular_file_error(file) is None:
                found.append(file)
    return found


def read_gltf(path: Path, root: Path | None = None) -> MeshFile:
    """Every triangle primitive of the default scene, with its node's world transform.

    Values of the wrong JSON type anywhere are a :class:`MeshFileError` naming the file
    (the keys read for drawing are checked by name; the rest by the guard below)."""
    try:
        return _read_gltf(path, root)
    except MeshFileError:
        raise
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError,
            RecursionError, struct.error) as exc:
        raise MeshFileError(f"{path}: not valid glTF 2.0 ({type(exc).__name__}: "
                            f"{printable(str(exc), 80)})") from None


def _read_gltf(path: Path, root: Path | None) -> MeshFile:
    document = _Document(path, root)
    unused = Unused(str(path))
    doc = document.json
    for name in doc.get("extensionsRequired", []):
        if name not in SUPPORTED_EXTENSIONS:
            raise MeshFileError(f"{path}: extensionsRequired: the file needs {name}, which refshade "
                                "does not read")
    for name in doc.get("extensionsUsed", []):
        if name not in SUPPORTED_EXTENSIONS and name not in NODE_EXTENSIONS:
            unused.note(f"extension {name}", "extensionsUsed")
    for name, what in UNUSED_TOP_LEVEL.items():
        if doc.get(name):
            unused.note(what, name)
    nodes = doc.get("nodes", [])
    scenes = doc.get("scenes", [])
    if scenes:
        roots = list(document.item("scenes", doc.get("scene", 0), "scene").get("nodes", []))
    else:
        children = {c for node in nodes for c in node.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]

    positions, normals, faces, colors, ids = [], [], [], [], []
    materials: list[dict[str, Any] | None] = []
    material_slot: dict[int, int] = {}
    base_colors: list[RGB] = []
    any_colors = False
    offset = 0
    stack = [(root, np.eye(4), f"nodes[{root}]") for root in reversed(roots)]
    visited: set[int] = set()
    while stack:
        index, parent, key = stack.pop()
        if index in visited:
            raise MeshFileError(f"{path}: {key}: the node hierarchy has a cycle")
        visited.add(index)
        node = document.item("nodes", index, key)
        world = parent @ _node_matrix(node, f"{path}: {key}")
        if not np.all(np.isfinite(world)) or np.abs(world).max() > MAX_MAGNITUDE:
            raise MeshFileError(f"{path}: {key}: the node's world transform is not finite")
        for child in reversed(_list(node.get("children", []), f"{path}: {key}.children")):
            stack.append((child, world, f"nodes[{child}]"))
        if "camera" in node:
            unused.note("cameras (the scene file's camera is used)", f"{key}.camera")
        if "KHR_lights_punctual" in node.get("extensions", {}):
            unused.note("lights (the scene file's lights are used)", f"{key}.extensions")
        if "mesh" not in node:
            continue
        mesh = document.item("meshes", node["mesh"], f"{key}.mesh")
        for p, primitive in enumerate(mesh.get("primitives", [])):
            where = f"meshes[{node['mesh']}].primitives[{p}]"
            mode = primitive.get("mode", 4)
            if mode in (0, 1, 2, 3):
                unused.note("points and lines (not drawn)", f"{where}.mode")
                continue
            attributes = primitive.get("attributes", {})
            for name in attributes:
                if name not in ("POSITION", "NORMAL", "COLOR_0"):
                    unused.note(f"attribute {name.split('_')[0]}", f"{where}.attributes.{name}")
            if primitive.get("targets"):
                unused.note("morph targets", f"{where}.targets")
            if "POSITION" not in attributes:
                raise MeshFileError(f"{path}: {where}.attributes: no POSITION")
            local = document.accessor(attributes["POSITION"], f"{where}.attributes.POSITION")[:, :3]
            count = len(local)
            vertex_index = (document.accessor(primitive["indices"], f"{where}.indices")[:, 0]
                            if "indices" in primitive else np.arange(count))
            if len(vertex_index) and (vertex_index.min() < 0 or vertex_index.max() >= count):
                raise MeshFileError(f"{path}: {where}.indices: index out of range 0..{count - 1}")
            triangles = vertex_index[_triangles(mode, len(vertex_index), f"{path}: {where}")]
            world_positions = local @ world[:3, :3].T + world[:3, 3]
            mirrored = np.linalg.det(world[:3, :3]) < 0
            if mirrored:
                triangles = triangles[:, ::-1]
            if "COLOR_0" in attributes:
                any_colors = True
                c = document.accessor(attributes["COLOR_0"], f"{where}.attributes.COLOR_0")[:, :3]
                if len(c) != count:
                    raise MeshFileError(f"{path}: {where}.attributes.COLOR_0: {len(c)} colours "
                                        f"for {count} positions")
            else:
                c = np.ones((count, 3))
            if "NORMAL" in attributes:
                n = document.accessor(attributes["NORMAL"], f"{where}.attributes.NORMAL")[:, :3]
                if len(n) != count:
                    raise MeshFileError(f"{path}: {where}.attributes.NORMAL: {len(n)} normals "
                                        f"for {count} positions")
                n = normalize(n @ normal_matrix(world).T)
            else:                       # flat normals (spec 3.7.2.1): one vertex per corner
                corner = world_positions[triangles]
                n = np.repeat(normalize(np.cross(corner[:, 1] - corner[:, 0],
                                                 corner[:, 2] - corner[:, 0])), 3, axis=0)
                world_positions, c = corner.reshape(-1, 3), c[triangles.ravel()]
                triangles = np.arange(3 * len(triangles)).reshape(-1, 3)
            slot = primitive.get("material", -1)
            if slot not in material_slot:
                material: dict[str, Any] | None = None
                base: RGB = (1.0, 1.0, 1.0)
                if slot != -1:
                    material, base = _material(document, slot, unused)
                material_slot[slot] = len(materials)
                materials.append(material)
                base_colors.append(base)
            positions.append(world_positions)
            normals.append(n)
            faces.append(triangles + offset)
            colors.append(c * np.asarray(base_colors[material_slot[slot]]))
            ids.append(np.full(len(triangles), material_slot[slot], dtype=np.int64))
            offset += len(world_positions)
    if not faces or not sum(len(f) for f in faces):
        raise MeshFileError(f"{path}: no triangles in the default scene")
    unused.warn()
    rgba = np.concatenate([np.concatenate(colors), np.ones((offset, 1))], axis=1)
    return MeshFile(positions=np.concatenate(positions), faces=np.concatenate(faces),
                    normals=np.concatenate(normals), colors=rgba if any_colors else None,
                    material_ids=np.concatenate(ids), materials=materials,
                    color_material=ColorMaterial("front_and_back", "ambient_and_diffuse")
                    if any_colors else None)

