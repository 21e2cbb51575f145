"""PLY (Stanford): binary little-endian (default) or ASCII; double-precision positions, float normals.

Import reads the ``vertex`` element's ``x``/``y``/``z`` and the ``face``
element's index list (polygons triangulated as fans), in ASCII or binary of
either byte order; every other element and property is skipped.
"""

from __future__ import annotations

import io
from array import array
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from service.budget import MAX_TRIANGLES
from service.errors import ExchangeError
from service.mesh import MeshData

from .registry import Handler, Written
from .scene import MeshScene, flat_colors

if TYPE_CHECKING:
    from .formats import ExportOptions

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}

#: Most elements a PLY header may declare (a hostile header could claim 2**32).
MAX_ELEMENTS = 50_000_000


def write(mesh: MeshData, name: str, ascii: bool = False, colors: NDArray[np.uint8] | None = None) -> bytes:
    """PLY bytes of ``mesh``; ``colors`` ((n, 3) uint8 sRGB, optional) as vertex ``red``/``green``/``blue``."""
    has_normals = mesh.normals is not None
    header = ["ply", "format ascii 1.0" if ascii else "format binary_little_endian 1.0",
              # the header is ASCII: other characters of the name become '?'
              f"comment Knotwork {name.strip().encode('ascii', 'replace').decode('ascii') or 'model'}, millimetres",
              f"element vertex {mesh.vertices.shape[0]}",
              "property double x", "property double y", "property double z"]
    if has_normals:
        header += ["property float nx", "property float ny", "property float nz"]
    if colors is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    header += [f"element face {mesh.triangles.shape[0]}", "property list uchar int vertex_indices", "end_header"]
    head = ("\n".join(header) + "\n").encode("ascii")
    if ascii:
        buffer = io.StringIO()
        columns = [mesh.vertices]
        fmt = "%.17g %.17g %.17g"
        if has_normals:
            columns.append(mesh.normals)  # type: ignore[arg-type]
            fmt += " %.9g %.9g %.9g"
        if colors is not None:
            columns.append(colors.astype(np.float64))
            fmt += " %d %d %d"
        np.savetxt(buffer, np.concatenate(columns, axis=1), fmt=fmt)
        np.savetxt(buffer, mesh.triangles, fmt="3 %d %d %d")
        return head + buffer.getvalue().encode("ascii")
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    if has_normals:
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    vertices = np.zeros(mesh.vertices.shape[0], dtype=fields)
    for k, axis in enumerate("xyz"):
        vertices[axis] = mesh.vertices[:, k]
        if has_normals:
            vertices["n" + axis] = mesh.normals[:, k]  # type: ignore[index]
    if colors is not None:
        for k, channel in enumerate(("red", "green", "blue")):
            vertices[channel] = colors[:, k]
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
        raise ExchangeError(f"PLY header: unknown property type {name[:40]!r}", "file")
    return _TYPES[name]


def _is_indices(prop: tuple[str, ...]) -> bool:
    return prop[-1] in ("vertex_indices", "vertex_index")


def _list_types(prop: tuple[str, ...]) -> tuple[str, str]:
    """The count and item types of a ``property list <count> <item> <name>``: an integer count type, and
    integer items for the vertex indices."""
    if len(prop) != 4:
        raise ExchangeError(f"PLY header: a list property needs a count type, an item type and a name, got "
                            f"{' '.join(prop)[:80]!r}", "file")
    count_type, item_type = _type(prop[1]), _type(prop[2])
    if count_type[0] == "f" or (_is_indices(prop) and item_type[0] == "f"):
        raise ExchangeError(f"PLY header: list {prop[3][:40]!r} must have integer count and index types", "file")
    return count_type, item_type


class _Fans:
    """Triangles of polygons (fans), gathered as 8-byte integers against ``MAX_TRIANGLES``."""

    def __init__(self) -> None:
        self.corners = array("q")

    def add(self, polygon: Sequence[int]) -> None:
        if len(polygon) < 3:
            return
        if len(self.corners) // 3 + len(polygon) - 2 > MAX_TRIANGLES:
            raise ExchangeError(f"the PLY file holds more than {MAX_TRIANGLES} triangles", "file")
        first = polygon[0]
        for k in range(1, len(polygon) - 1):
            self.corners.extend((first, polygon[k], polygon[k + 1]))

    def triangles(self) -> NDArray[np.int64]:
        return np.frombuffer(self.corners, dtype=np.int64).reshape(-1, 3).copy()


def _read_ascii(body: bytes, elements: list[tuple[str, int, list[tuple[str, ...]]]]) -> tuple[
        NDArray[np.float64], NDArray[np.int64]]:
    tokens = body.split()
    position = 0
    vertices = None
    fans = _Fans()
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
        for prop in properties:
            if prop[0] == "list":
                _list_types(prop)
        for _ in range(n):
            for prop in properties:
                if position >= len(tokens):
                    raise ExchangeError(f"the PLY file is truncated ({name} data)", "file")
                if prop[0] != "list":
                    position += 1
                    continue
                count = int(tokens[position])
                if not 0 <= count <= len(tokens) - position - 1:
                    raise ExchangeError(f"the PLY file is truncated or malformed ({name} list of {count} items)",
                                        "file")
                if name == "face" and _is_indices(prop):
                    fans.add([int(t) for t in tokens[position + 1:position + 1 + count]])
                position += 1 + count
    return _finish(vertices, fans.triangles())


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
            raise ExchangeError(f"PLY element {name[:40]!r}: only a face element with one index list is supported",
                                "file")
        count_type, index_type = _list_types(properties[0])
        if index_type[0] == "f":
            raise ExchangeError("PLY header: the face list must have an integer index type", "file")
        triangles, offset = _binary_faces(body, offset, n, np.dtype(order + count_type),
                                          np.dtype(order + index_type))
    return _finish(vertices, triangles)


def _binary_faces(body: bytes, offset: int, n: int, count_type: np.dtype[Any], index_type: np.dtype[Any]) -> tuple[
        NDArray[np.int64], int]:
    """Triangles of ``n`` binary faces at ``offset`` of ``body`` and the offset after them.

    Every read is checked against the bytes present first. Faces that all
    have the first face's corner count (all triangles, all quads) are read
    in one block; mixed polygons are walked face by face.
    """
    if n == 0:
        return np.empty((0, 3), dtype=np.int64), offset
    if offset + count_type.itemsize > len(body):
        raise ExchangeError("the PLY file is truncated (face data)", "file")
    first = int(np.frombuffer(body, dtype=count_type, count=1, offset=offset)[0])
    if 3 <= first <= 255:
        row = np.dtype([("n", count_type), ("v", index_type, first)])
        if offset + n * row.itemsize <= len(body):
            block = np.frombuffer(body, dtype=row, count=n, offset=offset)
            if np.all(block["n"] == first):
                if n * (first - 2) > MAX_TRIANGLES:
                    raise ExchangeError(f"the PLY file holds more than {MAX_TRIANGLES} triangles", "file")
                corners = block["v"].astype(np.int64)
                fan = np.arange(1, first - 1)
                triangles = np.stack((np.repeat(corners[:, :1], first - 2, axis=1), corners[:, fan],
                                      corners[:, fan + 1]), axis=-1).reshape(-1, 3)
                return triangles, offset + n * row.itemsize
    fans = _Fans()
    for _ in range(n):
        if offset + count_type.itemsize > len(body):
            raise ExchangeError("the PLY file is truncated (face data)", "file")
        k = int(np.frombuffer(body, dtype=count_type, count=1, offset=offset)[0])
        offset += count_type.itemsize
        if k < 0 or offset + k * index_type.itemsize > len(body):
            raise ExchangeError(f"the PLY file is truncated or malformed (a face of {k} corners)", "file")
        fans.add(np.frombuffer(body, dtype=index_type, count=k, offset=offset).astype(np.int64).tolist())
        offset += k * index_type.itemsize
    return fans.triangles(), offset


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


def vertex_colors(scene: MeshScene) -> NDArray[np.uint8] | None:
    """(n, 3) uint8 sRGB of each vertex of ``scene.flat``: the colour of a triangle using it.

    A vertex shared by triangles of different colours (a face-colour boundary) takes one of them;
    a vertex of no coloured triangle is white (glTF's and most viewers' default). None when the
    document has no colour at all.
    """
    triangle = flat_colors(scene)
    if triangle is None:
        return None
    colors = np.full((scene.flat.vertices.shape[0], 3), 255, dtype=np.uint8)
    coloured = ~np.isnan(triangle[:, 0])
    values = np.rint(triangle[coloured] * 255).astype(np.uint8)
    for corner in range(3):
        colors[scene.flat.triangles[coloured, corner]] = values
    return colors


def write_file(scene: MeshScene, options: ExportOptions) -> Written:
    """:func:`write` of every instance placed, with vertex colours when the document has colours."""
    return Written(write(scene.flat, scene.model.name, options.ascii, vertex_colors(scene)))


HANDLERS = {"ply": Handler("mesh", read=read, write=write_file)}
