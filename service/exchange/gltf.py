"""glTF 2.0 binary (GLB): one mesh, positions, normals and indices; Y-up.

glTF is Y-up with metres as its nominal unit; CAD is Z-up. The exporter
rotates by -90 degrees about X, ``(x, y, z) -> (x, z, -y)``, and keeps
millimetre values (what build123d and cadquery do; viewers scale to fit).
The importer rotates back, ``(x, y, z) -> (x, -z, y)``. The model color
becomes the material's ``baseColorFactor`` (glTF colors are linear, so the
sRGB color is linearised).

Import reads every triangle primitive of the default scene's node tree with
node transforms applied (matrix or translation/rotation/scale). Only GLB with
its embedded binary buffer is read (no external files); Draco and sparse
accessors are refused with a clear error.
"""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np
from numpy.typing import NDArray

from service.model import Color
from service.occ.meshing import MeshData

from .errors import ExchangeError

_MAGIC = b"glTF"
_JSON = 0x4E4F534A
_BIN = 0x004E4942
_COMPONENTS = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}

#: Z-up (CAD) to Y-up (glTF): a -90 degree rotation about X.
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _linear(channel: float) -> float:
    """sRGB to linear (IEC 61966-2-1)."""
    return channel / 12.92 if channel <= 0.04045 else ((channel + 0.055) / 1.055) ** 2.4


def _pad(chunk: bytes, fill: bytes) -> bytes:
    return chunk + fill * ((4 - len(chunk) % 4) % 4)


def write(mesh: MeshData, name: str, color: Color | None = None) -> bytes:
    """GLB bytes of ``mesh`` (Y-up, float32 positions and normals, uint32 indices)."""
    positions = (mesh.vertices @ Z_UP_TO_Y_UP.T).astype("<f4")
    indices = mesh.triangles.astype("<u4").reshape(-1)
    blobs = [positions.tobytes()]
    accessors: list[dict[str, Any]] = [{
        "bufferView": 0, "componentType": 5126, "count": int(positions.shape[0]), "type": "VEC3",
        "min": positions.min(axis=0).astype(float).tolist(), "max": positions.max(axis=0).astype(float).tolist(),
    }]
    attributes = {"POSITION": 0}
    if mesh.normals is not None:
        normals = (mesh.normals @ Z_UP_TO_Y_UP.T).astype("<f4")
        blobs.append(normals.tobytes())
        accessors.append({"bufferView": 1, "componentType": 5126, "count": int(normals.shape[0]), "type": "VEC3"})
        attributes["NORMAL"] = 1
    blobs.append(indices.tobytes())
    accessors.append({"bufferView": len(blobs) - 1, "componentType": 5125, "count": int(indices.size),
                      "type": "SCALAR"})
    views = []
    offset = 0
    for k, blob in enumerate(blobs):
        target = 34963 if k == len(blobs) - 1 else 34962
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob), "target": target})
        offset += len(blob)
    binary = b"".join(blobs)
    base = [1.0, 1.0, 1.0, 1.0] if color is None else [_linear(c) for c in color] + [1.0]
    document = {
        "asset": {"version": "2.0", "generator": "Knotwork"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [{"name": name, "primitives": [{"attributes": attributes, "indices": len(accessors) - 1,
                                                  "mode": 4, "material": 0}]}],
        "materials": [{"name": "default", "doubleSided": False,
                       "pbrMetallicRoughness": {"baseColorFactor": base, "metallicFactor": 0.0,
                                                "roughnessFactor": 0.6}}],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": views,
        "accessors": accessors,
    }
    json_chunk = _pad(json.dumps(document, separators=(",", ":")).encode("utf-8"), b" ")
    bin_chunk = _pad(binary, b"\x00")
    total = 12 + 8 + len(json_chunk) + 8 + len(bin_chunk)
    return (struct.pack("<4sII", _MAGIC, 2, total) + struct.pack("<II", len(json_chunk), _JSON) + json_chunk
            + struct.pack("<II", len(bin_chunk), _BIN) + bin_chunk)


def read(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (Z-up) and triangles of GLB ``data``, node transforms applied."""
    if len(data) == 0:
        raise ExchangeError("the file is empty", "file")
    if len(data) < 20 or data[:4] != _MAGIC:
        raise ExchangeError("not a GLB file: it does not start with 'glTF'", "file")
    _, version, total = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise ExchangeError(f"only glTF 2.0 is supported, the file says version {version}", "file")
    if total > len(data):
        raise ExchangeError(f"the GLB file is truncated ({len(data)} of {total} bytes)", "file")
    document: dict[str, Any] | None = None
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
            except (UnicodeDecodeError, ValueError) as exc:
                raise ExchangeError(f"the GLB file's JSON chunk is not valid JSON ({exc})", "file") from None
        elif kind == _BIN and not binary:
            binary = data[start:start + length]
        offset = start + length
    if not isinstance(document, dict):
        raise ExchangeError("the GLB file has no JSON chunk", "file")
    try:
        vertices, triangles = _meshes(document, binary)
    except ExchangeError:
        raise
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise ExchangeError(f"the GLB file is malformed ({type(exc).__name__}: {exc})", "file") from None
    if triangles.shape[0] == 0:
        raise ExchangeError("the GLB file holds no triangles", "file")
    return vertices @ Z_UP_TO_Y_UP, triangles


def _accessor(document: dict[str, Any], binary: bytes, index: int) -> NDArray[Any]:
    accessor = document["accessors"][index]
    if "sparse" in accessor:
        raise ExchangeError("sparse glTF accessors are not supported", "file")
    dtype = np.dtype(_COMPONENTS[int(accessor["componentType"])])
    width = _WIDTH[accessor["type"]]
    count = int(accessor["count"])
    view = document["bufferViews"][int(accessor["bufferView"])]
    if int(view.get("buffer", 0)) != 0 or "uri" in document["buffers"][0]:
        raise ExchangeError("only GLB with its embedded binary buffer is supported (no external files)", "file")
    start = int(view.get("byteOffset", 0)) + int(accessor.get("byteOffset", 0))
    stride = int(view.get("byteStride", 0)) or dtype.itemsize * width
    need = start + stride * (count - 1) + dtype.itemsize * width if count else start
    if count < 0 or need > len(binary) or start < 0:
        raise ExchangeError("the GLB file is malformed: an accessor runs past its buffer", "file")
    if stride == dtype.itemsize * width:
        values = np.frombuffer(binary, dtype=dtype, count=count * width, offset=start).reshape(count, width)
    else:
        rows = np.lib.stride_tricks.as_strided(
            np.frombuffer(binary, dtype=np.uint8, offset=start), shape=(count, dtype.itemsize * width),
            strides=(stride, 1))
        values = np.ascontiguousarray(rows).view(dtype).reshape(count, width)
    return values


def _node_matrix(node: dict[str, Any]) -> NDArray[np.float64]:
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    matrix = np.eye(4)
    x, y, z, w = node.get("rotation", [0.0, 0.0, 0.0, 1.0])
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    matrix[:3, :3] = rotation * np.array(node.get("scale", [1.0, 1.0, 1.0]), dtype=np.float64)
    matrix[:3, 3] = node.get("translation", [0.0, 0.0, 0.0])
    return matrix


def _meshes(document: dict[str, Any], binary: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    nodes = document.get("nodes", [])
    scenes = document.get("scenes", [])
    if scenes:
        roots = scenes[int(document.get("scene", 0))].get("nodes", [])
    else:
        roots = list(range(len(nodes)))
    vertices: list[NDArray[np.float64]] = []
    triangles: list[NDArray[np.int64]] = []
    offset = 0
    stack = [(int(r), np.eye(4), 0) for r in roots]
    visited = 0
    while stack:
        index, parent, depth = stack.pop()
        visited += 1
        if depth > 64 or visited > 100_000:
            raise ExchangeError("the GLB node tree is too deep or cyclic", "file")
        node = nodes[index]
        matrix = parent @ _node_matrix(node)
        if "mesh" in node:
            for primitive in document["meshes"][int(node["mesh"])]["primitives"]:
                if "extensions" in primitive and "KHR_draco_mesh_compression" in primitive["extensions"]:
                    raise ExchangeError("Draco-compressed glTF meshes are not supported", "file")
                if int(primitive.get("mode", 4)) != 4:
                    continue
                points = _accessor(document, binary, int(primitive["attributes"]["POSITION"])).astype(np.float64)
                if "indices" in primitive:
                    corners = _accessor(document, binary, int(primitive["indices"])).reshape(-1).astype(np.int64)
                else:
                    corners = np.arange(points.shape[0], dtype=np.int64)
                if corners.size % 3 or (corners.size and (corners.min() < 0 or corners.max() >= points.shape[0])):
                    raise ExchangeError("the GLB file is malformed: bad triangle indices", "file")
                placed = points @ matrix[:3, :3].T + matrix[:3, 3]
                if np.linalg.det(matrix[:3, :3]) < 0:
                    corners = corners.reshape(-1, 3)[:, [0, 2, 1]].reshape(-1)
                vertices.append(placed)
                triangles.append(corners.reshape(-1, 3) + offset)
                offset += points.shape[0]
        for child in node.get("children", []):
            stack.append((int(child), matrix, depth + 1))
    if not vertices:
        return np.empty((0, 3)), np.empty((0, 3), dtype=np.int64)
    all_vertices = np.concatenate(vertices)
    if not np.all(np.isfinite(all_vertices)):
        raise ExchangeError("the GLB file has non-finite coordinates", "file")
    return all_vertices, np.concatenate(triangles)
