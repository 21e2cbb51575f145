"""glTF 2.0 binary (GLB): the document's node tree over one mesh per part; Y-up.

Export (:func:`write_scene`): every node of the document is a glTF node with
its name and local placement (translation, unit-quaternion rotation, uniform
scale); each part's vertices are stored once (float32 positions, unit
normals, ``uint16``/``uint32`` indices shared by all its instances), with one
primitive per colour it shows (face colours, else the instance's effective
colour) and one PBR material per distinct colour (glTF colours are linear:
the sRGB colour is linearised into ``baseColorFactor``). An instance coloured
unlike its part gets its own glTF mesh over the same accessors (a glTF node
cannot override a material). The written file passes the Khronos
glTF-Validator with no error (tests/test_mesh_scene.py).

With ``compression="draco"`` (asked for, never by default) every primitive is
Draco-compressed instead (``KHR_draco_mesh_compression``, required;
:mod:`service.exchange.draco`): the same nodes, meshes and materials, each
primitive holding the vertices its triangles use, quantized on its part's
grid within a tenth of the export's tolerance (the bound is added to the
deviation; tests/test_draco.py).

glTF is Y-up with metres as its nominal unit; CAD is Z-up. The exporter
rotates by -90 degrees about X, ``(x, y, z) -> (x, z, -y)``: positions and
normals by ``R`` (:data:`Z_UP_TO_Y_UP`), each local transform conjugated to
``R M R^T``, so the placed world coordinates are the rotated CAD ones; it
keeps millimetre values (what build123d and cadquery do; viewers scale to
fit). The importer rotates back, ``(x, y, z) -> (x, -z, y)``.

Import reads every triangle primitive of the default scene's node tree with
node transforms applied (matrix or translation/rotation/scale). Only GLB with
its embedded binary buffer is read (no external files); Draco and sparse
accessors are refused with a clear error.
"""
from __future__ import annotations

import json
import math
import struct
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from service.budget import MAX_TRIANGLES
from service.errors import ExchangeError
from service.mesh import MeshData, float32_rounding, vertex_normals
from service.model import IDENTITY, Color, ModelError, similarity

from . import draco
from .registry import Handler, Written
from .scene import MeshScene, ReadNode, ReadPart, SceneRead, settle_colors, triangle_colors

if TYPE_CHECKING:
    from .formats import ExportOptions

_MAGIC = b"glTF"
_JSON = 0x4E4F534A
_BIN = 0x004E4942
_COMPONENTS = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_COMPONENT_NAMES = {5120: "BYTE", 5121: "UNSIGNED_BYTE", 5122: "SHORT", 5123: "UNSIGNED_SHORT",
                    5125: "UNSIGNED_INT", 5126: "FLOAT"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
#: What the importer reads, per use: (component types, accessor type).
_USAGES = {"POSITION": ({5126}, "VEC3"), "indices": ({5121, 5123, 5125}, "SCALAR")}

#: glTF 2.0's bounds of ``bufferView.byteStride`` (bytes; a multiple of 4 too).
MIN_STRIDE = 4
MAX_STRIDE = 252
#: Largest integer (count, offset, length) a GLB may give: nothing in a file of at most
#: ``MAX_IMPORT_BYTES`` can be larger, and it keeps every sum of them far from overflow.
MAX_GLTF_INTEGER = 2**32
#: Most nodes a GLB's node tree may have or visit (instancing one mesh many times
#: is bounded by ``MAX_TRIANGLES`` as well), and the deepest nesting.
MAX_GLTF_NODES = 100_000
MAX_GLTF_DEPTH = 64

#: Z-up (CAD) to Y-up (glTF): a -90 degree rotation about X.
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _linear(channel: float) -> float:
    """sRGB to linear (IEC 61966-2-1)."""
    return channel / 12.92 if channel <= 0.04045 else ((channel + 0.055) / 1.055) ** 2.4


def _pad(chunk: bytes, fill: bytes) -> bytes:
    return chunk + fill * ((4 - len(chunk) % 4) % 4)


def _trs(matrix: NDArray[np.float64]) -> dict[str, list[float]]:
    """A glTF node's ``translation``/``rotation``/``scale`` of a placement (defaults left out).

    glTF requires a node matrix to be decomposable into TRS; writing the parts themselves keeps the
    rotation a unit quaternion ``(x, y, z, w)``, as the validator checks.
    """
    if matrix is IDENTITY or np.array_equal(matrix, np.eye(4)):
        return {}
    scale, rotation, translation = similarity(matrix)
    out: dict[str, list[float]] = {}
    if np.any(translation != 0.0):
        out["translation"] = translation.tolist()
    if not np.array_equal(rotation, np.eye(3)):
        out["rotation"] = quaternion(rotation).tolist()
    if scale != 1.0:
        out["scale"] = [scale, scale, scale]
    return out


def quaternion(rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    """The unit quaternion ``(x, y, z, w)`` of a 3x3 rotation matrix.

    Shepperd's method, as scipy's ``Rotation.from_matrix`` computes it: of ``trace`` and the three diagonal
    entries, the largest decides which component is found from a square root, the others from sums and
    differences of off-diagonal pairs, so no division by a small number happens. (Written here rather than
    importing scipy.spatial for it: see ``geometry/__init__``; tested against scipy.)
    """
    m = rotation
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    choice = int(np.argmax([m[0, 0], m[1, 1], m[2, 2], trace]))
    q = np.empty(4)
    if choice == 3:
        q[:] = m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1], 1.0 + trace
    else:
        i, j, k = choice, (choice + 1) % 3, (choice + 2) % 3
        q[i] = 1.0 - trace + 2.0 * m[i, i]
        q[j] = m[j, i] + m[i, j]
        q[k] = m[k, i] + m[i, k]
        q[3] = m[k, j] - m[j, k]
    return q / np.linalg.norm(q)  # type: ignore[no-any-return]


def _y_up(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    """A Z-up placement in the Y-up frame: ``R M R^T`` (``R`` = :data:`Z_UP_TO_Y_UP`)."""
    if matrix is IDENTITY:
        return matrix
    rotation = np.eye(4)
    rotation[:3, :3] = Z_UP_TO_Y_UP
    return rotation @ matrix @ rotation.T


def _material(color: Color | None) -> dict[str, Any]:
    base = [1.0, 1.0, 1.0, 1.0] if color is None else [_linear(c) for c in color] + [1.0]
    name = "default" if color is None else "#" + "".join(f"{round(c * 255):02x}" for c in color)
    return {"name": name, "pbrMetallicRoughness": {"baseColorFactor": base, "metallicFactor": 0.0,
                                                   "roughnessFactor": 0.6}}


class _Buffer:
    """The BIN chunk being built: each blob 4-byte aligned, one buffer view per blob."""

    def __init__(self) -> None:
        self.blobs: list[bytes] = []
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []
        self.length = 0

    def add(self, array: NDArray[Any], component: int, kind: str, target: int, bounds: bool = False) -> int:
        """Append ``array`` as one buffer view and accessor; the accessor's index."""
        blob = array.tobytes()
        self.views.append({"buffer": 0, "byteOffset": self.length, "byteLength": len(blob), "target": target})
        blob = _pad(blob, b"\x00")
        self.blobs.append(blob)
        self.length += len(blob)
        accessor: dict[str, Any] = {"bufferView": len(self.views) - 1, "componentType": component,
                                    "count": int(array.shape[0]) if kind != "SCALAR" else int(array.size),
                                    "type": kind}
        if bounds:
            flat = array.reshape(accessor["count"], -1)
            accessor["min"] = flat.min(axis=0).tolist()
            accessor["max"] = flat.max(axis=0).tolist()
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def view(self, blob: bytes) -> int:
        """Append ``blob`` as one buffer view without a target (a Draco bitstream); the view's index."""
        self.views.append({"buffer": 0, "byteOffset": self.length, "byteLength": len(blob)})
        padded = _pad(blob, b"\x00")
        self.blobs.append(padded)
        self.length += len(padded)
        return len(self.views) - 1

    def described(self, component: int, kind: str, count: int, values: NDArray[Any] | None = None) -> int:
        """An accessor without a buffer view (its data is a Draco primitive's), with ``values``' min/max."""
        accessor: dict[str, Any] = {"componentType": component, "count": count, "type": kind}
        if values is not None:
            accessor["min"] = values.min(axis=0).tolist()
            accessor["max"] = values.max(axis=0).tolist()
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def _repeats_a_vertex(triangles: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Which triangles ((m, 3) indices) name a vertex twice: (m,) bool."""
    return ((triangles[:, 0] == triangles[:, 1]) | (triangles[:, 1] == triangles[:, 2])
            | (triangles[:, 0] == triangles[:, 2]))


def _draco_primitive(buffer: _Buffer, positions: NDArray[np.float64], normals: NDArray[np.float32],
                     corners: NDArray[np.int64], grid: draco.Grid) -> dict[str, Any] | None:
    """A primitive's ``attributes``, ``indices`` and Draco extension for ``corners`` ((m, 3) of the part's vertices).

    ``positions`` and ``normals`` ((n, 3), Y-up) are the part's; the triangles' own vertices are
    encoded on the part's grid. A triangle that repeats a vertex (no area; Draco drops it) is left
    out; None when no triangle is left.
    """
    corners = corners[~_repeats_a_vertex(corners)]
    if corners.shape[0] == 0:
        return None
    used, inverse = np.unique(corners, return_inverse=True)
    encoded = draco.encode(positions[used], normals[used].astype(np.float64), inverse.reshape(-1, 3), grid)
    count = int(encoded.positions.shape[0])
    return {
        "attributes": {"POSITION": buffer.described(5126, "VEC3", count, encoded.positions),
                       "NORMAL": buffer.described(5126, "VEC3", count)},
        "indices": buffer.described(5123 if count <= 65535 else 5125, "SCALAR", 3 * int(encoded.triangles.shape[0])),
        "extensions": {draco.EXTENSION: {"bufferView": buffer.view(encoded.data),
                                         "attributes": encoded.attribute_ids}},
    }


def _unit_normals(mesh: MeshData) -> NDArray[np.float32]:
    """Float32 unit vertex normals in the Y-up frame: the exact surface's, else area-weighted ones.

    A vertex of degenerate triangles only has no normal of its own; it gets the mean normal of its
    mesh (glTF requires unit normals on every vertex).
    """
    normals = mesh.normals if mesh.normals is not None else vertex_normals(mesh.vertices, mesh.triangles)
    normals = np.asarray(normals, dtype=np.float64) @ Z_UP_TO_Y_UP.T
    length = np.linalg.norm(normals, axis=1)
    bad = ~(length > 0.5)
    if np.any(bad):
        mean = normals[~bad].sum(axis=0) if np.any(~bad) else np.zeros(3)
        normals[bad] = mean / np.linalg.norm(mean) if np.linalg.norm(mean) > 0 else [0.0, 1.0, 0.0]
        length = np.linalg.norm(normals, axis=1)
    single = (normals / length[:, None]).astype("<f4")
    # Renormalised in float32 so every written normal is unit to float32 precision.
    return (single / np.linalg.norm(single, axis=1, keepdims=True)).astype("<f4")


def write_scene(scene: MeshScene, grids: Mapping[str, draco.Grid] | None = None) -> bytes:
    """GLB bytes of a document: its node tree over one glTF mesh per part, Y-up.

    Every document node is a glTF node (same order, names, local transforms as TRS); the root is
    the scene's one root node. Each part's vertices are written once (float32 positions and unit
    normals, ``uint16`` or ``uint32`` indices), one primitive per colour shown (face colours,
    else the instance's effective colour), each with a PBR material per distinct colour. An
    instance whose colour differs from its part's gets its own glTF mesh over the same accessors.
    Y-up (glTF) from Z-up (CAD): positions and normals rotated by :data:`Z_UP_TO_Y_UP`, each local
    transform conjugated by it, so the placed world coordinates are the rotated CAD ones.

    ``grids``: Draco-compress every primitive (``KHR_draco_mesh_compression``, required), each
    part's positions quantized on its grid (by part id, in the Y-up frame: :func:`draco_grids`);
    a primitive then holds the vertices its triangles use, and its accessors describe the decoded
    data (no buffer view). The node tree, transforms and materials are the same as without.
    """
    model = scene.model
    buffer = _Buffer()
    materials: dict[Color | None, int] = {}
    frames: dict[str, tuple[NDArray[np.float64], NDArray[np.float32]]] = {}
    attributes: dict[str, dict[str, int]] = {}
    groups: dict[str, list[tuple[NDArray[np.int64], dict[str, Any] | None]]] = {}
    meshes: list[dict[str, Any]] = []
    mesh_index: dict[tuple[str, tuple[Color | None, ...]], int | None] = {}
    node_index = {node.id: k for k, node in enumerate(model.nodes)}
    nodes: list[dict[str, Any]] = []
    effective = {instance.path[-1]: instance.color for instance in model.instances()}

    def primitive(part_id: str, mesh: MeshData, triangles: NDArray[np.int64]) -> dict[str, Any] | None:
        """The ``attributes`` and ``indices`` (and Draco extension) of the part's ``triangles``."""
        if part_id not in frames:
            frames[part_id] = (mesh.vertices @ Z_UP_TO_Y_UP.T, _unit_normals(mesh))
        positions, normals = frames[part_id]
        if grids is not None:
            return _draco_primitive(buffer, positions, normals, mesh.triangles[triangles], grids[part_id])
        if part_id not in attributes:
            attributes[part_id] = {
                "POSITION": buffer.add(positions.astype("<f4"), 5126, "VEC3", 34962, bounds=True),
                "NORMAL": buffer.add(normals, 5126, "VEC3", 34962),
            }
        small = mesh.vertices.shape[0] <= 65535
        corners = mesh.triangles[triangles].reshape(-1)
        return {"attributes": attributes[part_id],
                "indices": buffer.add(corners.astype("<u2" if small else "<u4"), 5123 if small else 5125, "SCALAR",
                                      34963)}

    def mesh_of(part_id: str, color: Color | None) -> int | None:
        mesh = scene.meshes.get(part_id)
        if mesh is None or mesh.triangles.shape[0] == 0:
            return None
        part = model.part(part_id)
        shown = triangle_colors(part, mesh, color)
        key = (part_id, tuple(c for c, _ in shown))
        if key in mesh_index:
            return mesh_index[key]
        known = groups.setdefault(part_id, [])
        primitives = []
        for group_color, triangles in shown:
            # A primitive's data depends on the triangles only: shared by every glTF mesh of the part.
            found = next((k for k, (t, _) in enumerate(known) if np.array_equal(t, triangles)), None)
            if found is None:
                known.append((triangles, primitive(part_id, mesh, triangles)))
                found = len(known) - 1
            fields = known[found][1]
            if fields is None:
                continue
            if group_color not in materials:
                materials[group_color] = len(materials)
            primitives.append({**fields, "mode": 4, "material": materials[group_color]})
        if primitives:
            meshes.append({"name": part.name, "primitives": primitives})
        mesh_index[key] = len(meshes) - 1 if primitives else None
        return mesh_index[key]

    for node in model.nodes:
        entry: dict[str, Any] = {"name": node.name}
        entry.update(_trs(_y_up(node.transform)))
        if node.children:
            entry["children"] = [node_index[child] for child in node.children]
        if node.part is not None:
            index = mesh_of(node.part, effective.get(node.id))
            if index is not None:
                entry["mesh"] = index
        nodes.append(entry)
    binary = b"".join(buffer.blobs)
    document: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "Knotwork"},
        "scene": 0,
        "scenes": [{"name": model.name, "nodes": [node_index[model.root]]}],
        "nodes": nodes,
        "extras": {"unit": "mm"} if model.unit is None else {"unit": "mm", "source_unit": model.unit},
    }
    if grids is not None and meshes:
        document.update(extensionsUsed=[draco.EXTENSION], extensionsRequired=[draco.EXTENSION])
    if meshes:
        document.update(meshes=meshes, materials=[_material(color) for color in materials],
                        buffers=[{"byteLength": len(binary)}], bufferViews=buffer.views, accessors=buffer.accessors)
    json_chunk = _pad(json.dumps(document, separators=(",", ":")).encode("utf-8"), b" ")
    chunks = struct.pack("<II", len(json_chunk), _JSON) + json_chunk
    if binary:
        chunks += struct.pack("<II", len(binary), _BIN) + binary
    return struct.pack("<4sII", _MAGIC, 2, 12 + len(chunks)) + chunks


def scene_rounding(scene: MeshScene) -> float:
    """How far the float32 positions move each placed vertex (mm): a part's rounding times its largest scale.

    The transforms are written as float64 JSON numbers; a rigid or uniformly scaled placement
    magnifies a displacement by exactly its scale.
    """
    scales = scene.max_scales()
    return max((float32_rounding(scene.meshes[p].vertices @ Z_UP_TO_Y_UP.T) * s for p, s in scales.items()),
               default=0.0)


def _parse(data: bytes) -> tuple[dict[str, Any], bytes]:
    """The JSON chunk and the BIN chunk of GLB ``data`` (sizes checked against the bytes present)."""
    if len(data) == 0:
        raise ExchangeError("the file is empty", "file")
    if len(data) < 20 or data[:4] != _MAGIC:
        raise ExchangeError("not a GLB file: it does not start with 'glTF'", "file")
    _, version, total = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise ExchangeError(f"only glTF 2.0 is supported, the file says version {version}", "file")
    if total > len(data):
        raise ExchangeError(f"the GLB file is truncated ({len(data)} of {total} bytes)", "file")
    document: Any = None
    binary = b""
    offset = 12
    while offset + 8 <= total:
        length, kind = struct.unpack_from("<II", data, offset)
        start = offset + 8
        if start + length > total:
            raise ExchangeError("the GLB file is truncated (a chunk runs past the end)", "file")
        if kind == _JSON and document is None:
            try:
                document = json.loads(data[start:start + length].decode("utf-8"))
            except (UnicodeDecodeError, ValueError, RecursionError) as exc:
                raise ExchangeError(f"the GLB file's JSON chunk is not valid JSON ({exc})", "file") from None
        elif kind == _BIN and not binary:
            binary = data[start:start + length]
        offset = start + length
    if not isinstance(document, dict):
        raise ExchangeError("the GLB file has no JSON chunk", "file")
    return document, binary


def _triangles(document: dict[str, Any], binary: bytes, primitive: Any, where: str
               ) -> tuple[dict[str, Any], dict[str, Any], NDArray[np.float64], NDArray[np.int64]] | None:
    """A triangle primitive's attributes, the primitive, its POSITION points and its corners, checked
    (``where`` names it); None for a primitive of another mode (lines, points)."""
    primitive = _object(primitive, where)
    extensions = primitive.get("extensions", {})
    if isinstance(extensions, dict) and "KHR_draco_mesh_compression" in extensions:
        raise ExchangeError("Draco-compressed glTF meshes are not supported", "file")
    if _integer(primitive.get("mode", 4), "primitive mode", 0, 6) != 4:
        return None
    attributes = _object(primitive.get("attributes"), "a primitive's attributes")
    if "POSITION" not in attributes:
        raise _malformed("a triangle primitive has no POSITION attribute")
    points = _accessor(document, binary, attributes["POSITION"], "POSITION").astype(np.float64)
    if "indices" in primitive:
        corners = _accessor(document, binary, primitive["indices"], "indices").reshape(-1).astype(np.int64)
    else:
        corners = np.arange(points.shape[0], dtype=np.int64)
    if corners.size % 3 or corners.max() >= points.shape[0]:
        raise _malformed(f"bad triangle indices (a multiple of 3 below {points.shape[0]} needed)")
    return attributes, primitive, points, corners


def read(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (Z-up) and triangles of GLB ``data``, node transforms applied.

    Every index, offset, length, stride and count of the JSON chunk is checked
    against the glTF 2.0 rules and against the bytes actually present before
    any byte is read (see :func:`_accessor`); a file breaking them is refused
    with an ``ExchangeError`` on ``"file"``.
    """
    document, binary = _parse(data)
    vertices, triangles = _meshes(document, binary)
    if triangles.shape[0] == 0:
        raise ExchangeError("the GLB file holds no triangles", "file")
    return vertices @ Z_UP_TO_Y_UP, triangles


def _malformed(what: str) -> ExchangeError:
    return ExchangeError(f"the GLB file is malformed: {what}", "file")


def _list(document: dict[str, Any], key: str) -> list[Any]:
    """``document[key]``, a JSON array (empty when absent)."""
    value = document.get(key, [])
    if not isinstance(value, list):
        raise _malformed(f"'{key}' is not an array")
    return value


def _object(value: Any, what: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _malformed(f"{what} is not an object")
    return value


def _integer(value: Any, what: str, low: int = 0, high: int = MAX_GLTF_INTEGER) -> int:
    """``value`` as an integer in [``low``, ``high``]: a JSON integer, not a bool, a float or a huge number."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise _malformed(f"{what} must be an integer in [{low}, {high}], got {_shown(value)}")
    return value


def _element(items: list[Any], index: Any, what: str) -> dict[str, Any]:
    """``items[index]`` for an ``index`` read from the file (an integer in range; no negative wrap-around)."""
    if not items:
        raise _malformed(f"{what} {_shown(index)} refers to an empty list")
    return _object(items[_integer(index, what, 0, len(items) - 1)], f"{what} {index}")


def _shown(value: Any) -> str:
    """A short rendering of a value read from the file, for error messages."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _numbers(value: Any, size: int, what: str) -> NDArray[np.float64]:
    """``value`` as ``size`` finite float64 numbers (a JSON array of numbers)."""
    if (not isinstance(value, list) or len(value) != size
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise _malformed(f"{what} must be an array of {size} numbers")
    numbers = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(numbers)):
        raise _malformed(f"{what} holds a non-finite number")
    return numbers


def _accessor(document: dict[str, Any], binary: bytes, index: Any, usage: str) -> NDArray[Any]:
    """The elements of accessor ``index``, an ``(count, width)`` array of its component type.

    ``usage`` is ``"POSITION"`` (float VEC3) or ``"indices"`` (unsigned
    SCALAR): the only component type / type pairs the importer reads. The
    accessor's layout is checked against the glTF 2.0 rules (section 3.6)
    and the bytes present, in this order: the buffer lies inside the BIN
    chunk; the buffer view lies inside the buffer; ``byteStride``, when
    given, is in [4, 252], a multiple of 4 and no less than an element (and
    only on vertex attributes); the accessor's offset is aligned to its
    component size (to 4 for vertex attributes) and its last element ends
    inside the buffer view. The elements are then copied out of a view of
    exactly the buffer view's bytes by slicing, so no byte outside it can be
    read whatever the file says.
    """
    accessor = _element(_list(document, "accessors"), index, "accessor")
    what = f"accessor {index}"
    if "sparse" in accessor:
        raise ExchangeError("sparse glTF accessors are not supported", "file")
    if "bufferView" not in accessor:
        raise ExchangeError(f"glTF accessors without a bufferView are not supported ({what})", "file")
    component = _integer(accessor.get("componentType"), f"{what} componentType", 0, 2**16)
    kind = accessor.get("type")
    if component not in _COMPONENTS or kind not in _WIDTH:
        raise _malformed(f"{what} has componentType {_shown(component)} and type {_shown(kind)}")
    allowed_components, allowed_kind = _USAGES[usage]
    if component not in allowed_components or kind != allowed_kind or accessor.get("normalized", False) is not False:
        raise ExchangeError(
            f"the GLB file's {usage} accessor must be {allowed_kind} of {_usage_components(usage)} (not normalized), "
            f"got {kind} of {_COMPONENT_NAMES[component]}", "file")
    dtype = np.dtype(_COMPONENTS[component])
    element = dtype.itemsize * _WIDTH[kind]
    count = _integer(accessor.get("count"), f"{what} count", 1, MAX_GLTF_INTEGER)

    view = _element(_list(document, "bufferViews"), accessor["bufferView"], f"{what} bufferView")
    buffer = _element(_list(document, "buffers"), view.get("buffer"), "bufferView buffer")
    if "uri" in buffer or view["buffer"] != 0:
        raise ExchangeError("only GLB with its embedded binary buffer is supported (no external files)", "file")
    buffer_length = _integer(buffer.get("byteLength"), "buffer byteLength", 1)
    if buffer_length > len(binary):
        raise _malformed(f"the buffer declares {buffer_length} bytes, the BIN chunk holds {len(binary)}")
    view_offset = _integer(view.get("byteOffset", 0), "bufferView byteOffset")
    view_length = _integer(view.get("byteLength"), "bufferView byteLength", 1)
    if view_offset + view_length > buffer_length:
        raise _malformed(f"a bufferView ({view_offset} + {view_length} bytes) runs past its buffer "
                         f"({buffer_length} bytes)")
    attribute = usage != "indices"
    if "byteStride" in view:
        if not attribute:
            raise _malformed(f"the bufferView of {what} ({usage}) has a byteStride")
        stride = _integer(view["byteStride"], "bufferView byteStride", MIN_STRIDE, MAX_STRIDE)
        if stride % 4 or stride < element:
            raise _malformed(f"bufferView byteStride {stride} is not a multiple of 4 at least the element size "
                             f"({element} bytes)")
    else:
        stride = element
    offset = _integer(accessor.get("byteOffset", 0), f"{what} byteOffset")
    alignment = 4 if attribute else dtype.itemsize
    if offset % alignment or (view_offset + offset) % dtype.itemsize:
        raise _malformed(f"{what} byteOffset {offset} is not aligned to {alignment} bytes")
    end = offset + stride * (count - 1) + element
    if end > view_length:
        raise _malformed(f"{what} ({count} elements of {element} bytes every {stride}) runs past its bufferView "
                         f"({end} > {view_length} bytes)")

    # Exactly the buffer view's bytes; numpy refuses an offset or count past the end of ``binary``.
    raw = np.frombuffer(binary, dtype=np.uint8, count=view_length, offset=view_offset)
    if stride == element:
        rows = raw[offset:end]
    else:
        # Rows by slicing: the first count - 1 rows are whole strides, the last only its element.
        head = raw[offset:offset + stride * (count - 1)].reshape(count - 1, stride)[:, :element]
        rows = np.concatenate((head.reshape(-1), raw[end - element:end]))
    return rows.view(dtype).reshape(count, _WIDTH[kind]).copy()


def _usage_components(usage: str) -> str:
    return " or ".join(_COMPONENT_NAMES[c] for c in sorted(_USAGES[usage][0]))


def _node_matrix(node: dict[str, Any], what: str) -> NDArray[np.float64]:
    """The local 4 x 4 transform of ``node`` (its ``matrix``, else translation * rotation * scale)."""
    if "matrix" in node:
        if any(key in node for key in ("translation", "rotation", "scale")):
            raise _malformed(f"{what} has both a matrix and translation/rotation/scale")
        return _numbers(node["matrix"], 16, f"{what} matrix").reshape(4, 4).T
    matrix = np.eye(4)
    x, y, z, w = _numbers(node.get("rotation", [0.0, 0.0, 0.0, 1.0]), 4, f"{what} rotation")
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    matrix[:3, :3] = rotation * _numbers(node.get("scale", [1.0, 1.0, 1.0]), 3, f"{what} scale")
    matrix[:3, 3] = _numbers(node.get("translation", [0.0, 0.0, 0.0]), 3, f"{what} translation")
    return matrix


def _meshes(document: dict[str, Any], binary: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Every triangle primitive of the default scene (or of every node), placed by its node transforms."""
    nodes = _list(document, "nodes")
    meshes = _list(document, "meshes")
    scenes = _list(document, "scenes")
    if len(nodes) > MAX_GLTF_NODES:
        raise _malformed(f"{len(nodes)} nodes (limit {MAX_GLTF_NODES})")
    if scenes:
        scene = _element(scenes, document.get("scene", 0), "scene")
        roots = scene.get("nodes", [])
        if not isinstance(roots, list):
            raise _malformed("a scene's nodes are not an array")
    else:
        roots = list(range(len(nodes)))
    vertices: list[NDArray[np.float64]] = []
    triangles: list[NDArray[np.int64]] = []
    offset = 0
    total_triangles = total_vertices = 0
    stack = [(r, np.eye(4), 0) for r in roots]
    visited = 0
    while stack:
        index, parent, depth = stack.pop()
        visited += 1
        if depth > MAX_GLTF_DEPTH or visited > MAX_GLTF_NODES:
            raise ExchangeError("the GLB node tree is too deep or cyclic", "file")
        node = _element(nodes, index, "node")
        matrix = parent @ _node_matrix(node, f"node {index}")
        if not np.all(np.isfinite(matrix)):
            raise _malformed(f"node {index}'s transform overflows")
        if "mesh" in node:
            primitives = _element(meshes, node["mesh"], f"node {index} mesh").get("primitives")
            if not isinstance(primitives, list):
                raise _malformed(f"mesh {node['mesh']} has no primitives array")
            for primitive in primitives:
                found = _triangles(document, binary, primitive, f"a primitive of mesh {node['mesh']}")
                if found is None:
                    continue
                attributes, primitive, points, corners = found
                # Instancing repeats a mesh per node: what is placed is bounded, not only what is stored.
                total_triangles += corners.size // 3
                total_vertices += points.shape[0]
                if total_triangles > MAX_TRIANGLES or total_vertices > 3 * MAX_TRIANGLES:
                    raise ExchangeError(f"the GLB file places more than {MAX_TRIANGLES} triangles "
                                        f"(or {3 * MAX_TRIANGLES} vertices)", "file")
                placed = points @ matrix[:3, :3].T + matrix[:3, 3]
                if np.linalg.det(matrix[:3, :3]) < 0:
                    corners = corners.reshape(-1, 3)[:, [0, 2, 1]].reshape(-1)
                vertices.append(placed)
                triangles.append(corners.reshape(-1, 3) + offset)
                offset += points.shape[0]
        children = node.get("children", [])
        if not isinstance(children, list):
            raise _malformed(f"node {index}'s children are not an array")
        stack.extend((child, matrix, depth + 1) for child in children)
    if not vertices:
        return np.empty((0, 3)), np.empty((0, 3), dtype=np.int64)
    all_vertices = np.concatenate(vertices)
    if not np.all(np.isfinite(all_vertices)):
        raise ExchangeError("the GLB file has non-finite coordinates", "file")
    return all_vertices, np.concatenate(triangles)


def _srgb(channel: float) -> float:
    """Linear to sRGB (IEC 61966-2-1), the inverse of :func:`_linear`."""
    return channel * 12.92 if channel <= 0.0031308 else 1.055 * channel ** (1 / 2.4) - 0.055


def _material_color(document: dict[str, Any], index: Any) -> Color | None:
    """The sRGB colour of material ``index`` (its ``baseColorFactor``); None for none, our white ``default``
    or a factor that is not four numbers in [0, 1]."""
    if index is None:
        return None
    material = _element(_list(document, "materials"), index, "material")
    pbr = material.get("pbrMetallicRoughness", {})
    factor = pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]) if isinstance(pbr, dict) else None
    try:
        values = _numbers(factor, 4, "baseColorFactor")
    except ExchangeError:
        return None
    if not np.all((values >= 0.0) & (values <= 1.0)):
        return None
    if material.get("name") == "default" and np.all(values == 1.0):
        return None
    red, green, blue = (round(min(1.0, max(0.0, _srgb(float(v)))), 6) for v in values[:3])
    return (red, green, blue)


def read_scene(data: bytes) -> SceneRead | None:
    """The node tree of GLB ``data``: glTF nodes -> nodes, each glTF mesh's vertex data -> one part.

    Every byte is checked as :func:`read` checks it (the same :func:`_accessor`). A glTF mesh used
    by several nodes (or several glTF meshes over the same accessors, as :func:`write_scene`
    writes an instance coloured unlike its part) is one part placed several times. A mesh's colour
    is that of its primitive with the most triangles: the first mesh's is the part's, a node whose
    mesh shows another colour gets it as its own. A node with a mesh and children becomes an
    assembly holding a node for its mesh first. Y-up to Z-up: positions rotated back, transforms
    conjugated. None when a node's transform is not a placement (a mirror, shear or non-uniform
    scale): the caller then reads the file flat (:func:`read`).
    """
    document, binary = _parse(data)
    nodes = _list(document, "nodes")
    meshes = _list(document, "meshes")
    scenes = _list(document, "scenes")
    if len(nodes) > MAX_GLTF_NODES:
        raise _malformed(f"{len(nodes)} nodes (limit {MAX_GLTF_NODES})")
    if scenes:
        scene = _element(scenes, document.get("scene", 0), "scene")
        roots = scene.get("nodes", [])
        if not isinstance(roots, list):
            raise _malformed("a scene's nodes are not an array")
    else:
        roots = list(range(len(nodes)))
    back = np.eye(4)
    back[:3, :3] = Z_UP_TO_Y_UP
    parts: list[ReadPart] = []
    part_of: dict[tuple[Any, ...], int] = {}
    mesh_found: dict[int, tuple[int, Color | None] | None] = {}
    placed = {"triangles": 0, "vertices": 0}

    def mesh_part(mesh_index: Any, where: str) -> tuple[int, Color | None] | None:
        """(part index, the mesh's colour) of a glTF mesh, read once; None when it has no triangles."""
        key_index = _integer(mesh_index, f"{where} mesh", 0, max(0, len(meshes) - 1))
        if key_index not in mesh_found:
            primitives = _element(meshes, key_index, f"{where} mesh").get("primitives")
            if not isinstance(primitives, list):
                raise _malformed(f"mesh {key_index} has no primitives array")
            points_list: list[NDArray[np.float64]] = []
            corners_list: list[NDArray[np.int64]] = []
            sizes: list[int] = []
            colors: list[Color | None] = []
            key: list[tuple[Any, Any]] = []
            bases: dict[Any, int] = {}
            offset = 0
            for primitive in primitives:
                found = _triangles(document, binary, primitive, f"a primitive of mesh {key_index}")
                if found is None:
                    continue
                attributes, primitive, points, corners = found
                key.append((attributes["POSITION"], primitive.get("indices")))
                # Primitives sharing one POSITION accessor share its vertices.
                position = attributes["POSITION"]
                if position not in bases:
                    bases[position] = offset
                    points_list.append(points)
                    offset += points.shape[0]
                base = bases[position]
                corners_list.append(corners.reshape(-1, 3) + base)
                sizes.append(corners.size // 3)
                colors.append(_material_color(document, primitive.get("material")))
            if not corners_list:
                mesh_found[key_index] = None
            else:
                signature = tuple(key)
                if signature not in part_of:
                    name = _element(meshes, key_index, f"{where} mesh").get("name")
                    vertices = np.concatenate(points_list) @ Z_UP_TO_Y_UP
                    if not np.all(np.isfinite(vertices)):
                        raise ExchangeError("the GLB file has non-finite coordinates", "file")
                    part_of[signature] = len(parts)
                    parts.append(ReadPart(name if isinstance(name, str) else None, vertices,
                                          np.concatenate(corners_list), colors[int(np.argmax(sizes))]))
                mesh_found[key_index] = (part_of[signature], colors[int(np.argmax(sizes))])
        return mesh_found[key_index]

    read: list[ReadNode | None] = []
    children_of: list[list[int]] = []
    shown: dict[int, Color | None] = {}

    def add(node: ReadNode | None) -> int:
        read.append(node)
        children_of.append([])
        return len(read) - 1

    top = add(None) if len(roots) != 1 else -1
    stack: list[tuple[Any, int, int]] = [(r, top, 0) for r in reversed(roots)]
    visited = 0
    while stack:
        index, parent, depth = stack.pop()
        visited += 1
        if depth > MAX_GLTF_DEPTH or visited > MAX_GLTF_NODES:
            raise ExchangeError("the GLB node tree is too deep or cyclic", "file")
        node = _element(nodes, index, "node")
        local = _node_matrix(node, f"node {index}")
        if not np.all(np.isfinite(local)):
            raise _malformed(f"node {index}'s transform overflows")
        try:
            similarity(local)
        except ModelError:
            return None
        local = back.T @ local @ back
        name = node.get("name") if isinstance(node.get("name"), str) else None
        children = node.get("children", [])
        if not isinstance(children, list):
            raise _malformed(f"node {index}'s children are not an array")
        found = mesh_part(node["mesh"], f"node {index}") if "mesh" in node else None
        if found is not None:
            part, color = found
            placed["triangles"] += int(parts[part].triangles.shape[0])
            placed["vertices"] += int(parts[part].vertices.shape[0])
            if placed["triangles"] > MAX_TRIANGLES or placed["vertices"] > 3 * MAX_TRIANGLES:
                raise ExchangeError(f"the GLB file places more than {MAX_TRIANGLES} triangles "
                                    f"(or {3 * MAX_TRIANGLES} vertices)", "file")
        if found is not None and not children:
            at = add(ReadNode(name, local, part=found[0]))
            shown[at] = found[1]
        else:
            at = add(ReadNode(name, local))
            if found is not None:
                leaf = add(ReadNode(name, np.eye(4), part=found[0]))
                children_of[at].append(leaf)
                shown[leaf] = found[1]
        if parent >= 0:
            children_of[parent].append(at)
        stack.extend((child, at, depth + 1) for child in reversed(children))
    if not parts:
        return None
    read, parts = settle_colors(read, parts, shown)
    scene_name = scenes[document.get("scene", 0)].get("name") if scenes and top == 0 else None
    out = []
    for k, found_node in enumerate(read):
        # None: the root over several scene roots.
        entry = found_node or ReadNode(scene_name if isinstance(scene_name, str) else None, np.eye(4))
        out.append(ReadNode(entry.name, entry.transform, entry.color, tuple(children_of[k]), entry.part))
    return SceneRead(tuple(out), tuple(parts), 0)


def export_tolerance(scene: MeshScene, options: ExportOptions) -> float:
    """The export's absolute tolerance (mm): the mesh's promise, else the options' (relative: times the diagonal)."""
    if scene.flat.tolerance is not None:
        return float(scene.flat.tolerance)
    if not options.relative or scene.flat.vertices.shape[0] == 0:
        return float(options.tolerance)
    box = scene.flat.vertices.max(axis=0) - scene.flat.vertices.min(axis=0)
    return float(options.tolerance * np.linalg.norm(box))


def draco_grids(scene: MeshScene, budget: float) -> dict[str, draco.Grid]:
    """Each meshed part's quantization grid (Y-up frame) for a placed error of at most ``budget`` (mm) where it can.

    A part placed with scale ``s`` magnifies its quantization error by ``s``, so its own budget is
    ``budget / s`` (:meth:`MeshScene.max_scales`).
    """
    grids: dict[str, draco.Grid] = {}
    for part_id, scale in scene.max_scales().items():
        vertices = scene.meshes[part_id].vertices
        if vertices.shape[0]:
            grids[part_id] = draco.part_grid(vertices @ Z_UP_TO_Y_UP.T, budget / scale)
    return grids


def write_file(scene: MeshScene, options: ExportOptions) -> Written:
    """:func:`write_scene`; GLB stores float32 coordinates (the rounding of the placed vertices measured).

    ``options.compression == "draco"``: Draco-compressed primitives, positions quantized so each
    placed vertex moves by at most :data:`service.exchange.draco.QUANTIZATION_SHARE` of the export's
    tolerance (more only where float32 itself rounds more: the bound is what is added to the
    deviation); the report's ``compression`` says how (bits, the bound).
    """
    if options.compression != "draco":
        return Written(write_scene(scene), rounding=scene_rounding(scene))
    grids = draco_grids(scene, draco.QUANTIZATION_SHARE * export_tolerance(scene, options))
    scales = scene.max_scales()
    bound = max((grid.bound() * scales[p] for p, grid in grids.items()), default=0.0)
    bits = [grid.bits for grid in grids.values()]
    report = {"compression": {"method": "draco", "extension": draco.EXTENSION,
                              "position_bits": [min(bits, default=0), max(bits, default=0)],
                              "normal_bits": draco.NORMAL_BITS, "level": draco.COMPRESSION_LEVEL,
                              "position_error": bound, "normal_angle": draco.NORMAL_ANGLE}}
    angle = math.degrees(draco.NORMAL_ANGLE)
    warning = (f"Draco compression: positions quantized to {min(bits, default=0)}-{max(bits, default=0)} bits per "
               f"coordinate, normals to {draco.NORMAL_BITS} bits (within {angle:.2g} degrees)")
    warnings = [warning]
    degenerate = sum(int(np.count_nonzero(_repeats_a_vertex(scene.meshes[p].triangles))) for p in grids)
    if degenerate:
        warnings.append(f"{degenerate} stored triangles repeat a vertex (no area): left out of the Draco primitives")
    return Written(write_scene(scene, grids), report=report, warnings=tuple(warnings), rounding=bound)


HANDLERS = {"glb": Handler("mesh", read=read, write=write_file, read_scene=read_scene)}
