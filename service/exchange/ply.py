"""PLY (Stanford): binary little-endian (default) or ASCII; double-precision positions, float normals.

Import reads the ``vertex`` element's ``x``/``y``/``z`` and the ``face``
element's index list (polygons triangulated as fans), in ASCII or binary of
either byte order; every other element and property is skipped.
"""

from __future__ import annotations

import io

import numpy as np
from numpy.typing import NDArray

from service.occ.meshing import MeshData

from .errors import ExchangeError

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}

#: Most elements a PLY header may declare (a hostile header could claim 2**32).
MAX_ELEMENTS = 50_000_000


def write(mesh: MeshData, name: str, ascii: bool = False) -> bytes:
    """PLY bytes of ``mesh``."""
    has_normals = mesh.normals is not None
    header = ["ply", "format ascii 1.0" if ascii else "format binary_little_endian 1.0",
              f"comment Knotwork {name.strip() or 'model'}, millimetres",
              f"element vertex {mesh.vertices.shape[0]}",
              "property double x", "property double y", "property double z"]
    if has_normals:
        header += ["property float nx", "property float ny", "property float nz"]
    header += [f"element face {mesh.triangles.shape[0]}", "property list uchar int vertex_indices", "end_header"]
    head = ("\n".join(header) + "\n").encode("ascii")
    if ascii:
        buffer = io.StringIO()
        if has_normals:
            np.savetxt(buffer, np.concatenate((mesh.vertices, mesh.normals), axis=1),  # type: ignore[arg-type]
                       fmt="%.17g %.17g %.17g %.9g %.9g %.9g")
        else:
            np.savetxt(buffer, mesh.vertices, fmt="%.17g %.17g %.17g")
        np.savetxt(buffer, mesh.triangles, fmt="3 %d %d %d")
        return head + buffer.getvalue().encode("ascii")
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    if has_normals:
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    vertices = np.zeros(mesh.vertices.shape[0], dtype=fields)
    for k, axis in enumerate("xyz"):
        vertices[axis] = mesh.vertices[:, k]
        if has_normals:
            vertices["n" + axis] = mesh.normals[:, k]  # type: ignore[index]
    faces = np.zeros(mesh.triangles.shape[0], dtype=[("n", "u1"), ("v", "<i4", 3)])
    faces["n"] = 3
    faces["v"] = mesh.triangles
    return head + vertices.tobytes() + faces.tobytes()


def read(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices and triangles of PLY ``data``."""
    if not data.strip():
        raise ExchangeError("the file is empty", "file")
    if not data.startswith(b"ply"):
        raise ExchangeError("not a PLY file: it does not start with 'ply'", "file")
    end = data.find(b"end_header")
    if end < 0:
        raise ExchangeError("not a PLY file: no end_header", "file")
    body_start = data.index(b"\n", end) + 1 if b"\n" in data[end:] else len(data)
    lines = data[:end].decode("latin-1").splitlines()
    form = None
    elements: list[tuple[str, int, list[tuple[str, ...]]]] = []
    for line in lines[1:]:
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format" and len(parts) >= 2:
            form = parts[1]
        elif parts[0] == "element" and len(parts) == 3:
            try:
                n = int(parts[2])
            except ValueError:
                raise ExchangeError(f"PLY header: element count {parts[2]!r} is not an integer", "file") from None
            if not 0 <= n <= MAX_ELEMENTS:
                raise ExchangeError(f"PLY header declares {n} {parts[1]} elements (limit {MAX_ELEMENTS})", "file")
            elements.append((parts[1], n, []))
        elif parts[0] == "property" and elements:
            elements[-1][2].append(tuple(parts[1:]))
        else:
            raise ExchangeError(f"PLY header: cannot read line {line!r}", "file")
    if form not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ExchangeError(f"PLY header: unknown format {form!r}", "file")
    body = data[body_start:]
    try:
        if form == "ascii":
            return _read_ascii(body, elements)
        return _read_binary(body, elements, "<" if form == "binary_little_endian" else ">")
    except (ValueError, IndexError, KeyError) as exc:
        if isinstance(exc, ExchangeError):
            raise
        raise ExchangeError(f"not a valid PLY file: {exc}", "file") from None


def _type(name: str) -> str:
    if name not in _TYPES:
        raise ExchangeError(f"PLY header: unknown property type {name!r}", "file")
    return _TYPES[name]


def _read_ascii(body: bytes, elements: list[tuple[str, int, list[tuple[str, ...]]]]) -> tuple[
        NDArray[np.float64], NDArray[np.int64]]:
    tokens = body.split()
    position = 0
    vertices = None
    triangles: list[tuple[int, int, int]] = []
    for name, n, properties in elements:
        if name == "vertex" and all(p[0] != "list" for p in properties):
            width = len(properties)
            block = np.array(tokens[position:position + n * width], dtype=np.float64)
            if block.size != n * width:
                raise ExchangeError("the PLY file is truncated (vertex data)", "file")
            block = block.reshape(n, width)
            names = [p[-1] for p in properties]
            vertices = block[:, [names.index("x"), names.index("y"), names.index("z")]]
            position += n * width
            continue
        for _ in range(n):
            for prop in properties:
                if prop[0] == "list":
                    count = int(tokens[position])
                    items = [int(t) for t in tokens[position + 1:position + 1 + count]]
                    position += 1 + count
                    if name == "face" and prop[-1] in ("vertex_indices", "vertex_index"):
                        triangles.extend((items[0], items[k], items[k + 1]) for k in range(1, count - 1))
                else:
                    position += 1
        if position > len(tokens):
            raise ExchangeError(f"the PLY file is truncated ({name} data)", "file")
    return _finish(vertices, np.array(triangles, dtype=np.int64).reshape(-1, 3))


def _read_binary(body: bytes, elements: list[tuple[str, int, list[tuple[str, ...]]]], order: str) -> tuple[
        NDArray[np.float64], NDArray[np.int64]]:
    offset = 0
    vertices = None
    triangles = np.empty((0, 3), dtype=np.int64)
    for name, n, properties in elements:
        if all(p[0] != "list" for p in properties):
            dtype = np.dtype([(p[-1], order + _type(p[0])) for p in properties])
            if offset + n * dtype.itemsize > len(body):
                raise ExchangeError(f"the PLY file is truncated ({name} data)", "file")
            block = np.frombuffer(body, dtype=dtype, count=n, offset=offset)
            offset += n * dtype.itemsize
            if name == "vertex":
                vertices = np.column_stack([block[a].astype(np.float64) for a in ("x", "y", "z")])
            continue
        if name != "face" or len(properties) != 1 or properties[0][0] != "list":
            raise ExchangeError(f"PLY element {name!r}: only a face element with one index list is supported", "file")
        count_type, index_type = _type(properties[0][1]), _type(properties[0][2])
        # Fast path: every face a triangle (what all mesh writers produce).
        row = np.dtype([("n", order + count_type), ("v", order + index_type, 3)])
        if offset + n * row.itemsize <= len(body):
            block = np.frombuffer(body, dtype=row, count=n, offset=offset)
            if np.all(block["n"] == 3):
                triangles = block["v"].astype(np.int64)
                offset += n * row.itemsize
                continue
        count_size = np.dtype(count_type).itemsize
        index_size = np.dtype(index_type).itemsize
        found: list[tuple[int, int, int]] = []
        for _ in range(n):
            if offset + count_size > len(body):
                raise ExchangeError("the PLY file is truncated (face data)", "file")
            k = int(np.frombuffer(body, dtype=order + count_type, count=1, offset=offset)[0])
            offset += count_size
            if offset + k * index_size > len(body):
                raise ExchangeError("the PLY file is truncated (face data)", "file")
            items = np.frombuffer(body, dtype=order + index_type, count=k, offset=offset).tolist()
            offset += k * index_size
            found.extend((items[0], items[j], items[j + 1]) for j in range(1, k - 1))
        triangles = np.array(found, dtype=np.int64).reshape(-1, 3)
    return _finish(vertices, triangles)


def _finish(vertices: NDArray[np.float64] | None, triangles: NDArray[np.int64]) -> tuple[
        NDArray[np.float64], NDArray[np.int64]]:
    if vertices is None or vertices.shape[0] == 0:
        raise ExchangeError("the PLY file holds no vertices", "file")
    if triangles.shape[0] == 0:
        raise ExchangeError("the PLY file holds no faces", "file")
    if triangles.min() < 0 or triangles.max() >= vertices.shape[0]:
        raise ExchangeError(f"PLY face index out of range (0..{vertices.shape[0] - 1})", "file")
    if not np.all(np.isfinite(vertices)):
        raise ExchangeError("the PLY file has non-finite coordinates", "file")
    return vertices, triangles
