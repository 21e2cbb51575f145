"""Wavefront OBJ: ``v`` / ``vn`` / ``f a//a b//b c//c``, millimetres, exact decimal coordinates.

Import accepts polygons (triangulated as fans), ``v/vt/vn`` index forms and
negative (relative) indices; materials and texture coordinates are ignored.
"""

from __future__ import annotations

import io
import re
from array import array
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from service.budget import MAX_TRIANGLES
from service.errors import ExchangeError
from service.mesh import MeshData

from .registry import Handler, Written

if TYPE_CHECKING:
    from .formats import ExportOptions
    from .scene import MeshScene

#: Longest OBJ line read (bytes): a polygon of some 100,000 corners. A longer line
#: would be split into that many Python objects at once.
MAX_OBJ_LINE_BYTES = 1024**2

_LINE_END = re.compile(rb"\r\n|\r|\n")


def write(mesh: MeshData, name: str) -> bytes:
    """OBJ text of ``mesh`` with vertex normals when it has them."""
    buffer = io.StringIO()
    buffer.write("# Knotwork OBJ, millimetres\n")
    buffer.write(f"o {name.strip() or 'knotwork'}\n")
    np.savetxt(buffer, mesh.vertices, fmt="v %.17g %.17g %.17g")
    faces = mesh.triangles + 1
    if mesh.normals is not None:
        np.savetxt(buffer, mesh.normals, fmt="vn %.9g %.9g %.9g")
        np.savetxt(buffer, np.repeat(faces, 2, axis=1), fmt="f %d//%d %d//%d %d//%d")
    else:
        np.savetxt(buffer, faces, fmt="f %d %d %d")
    return buffer.getvalue().encode("utf-8")


def _lines(data: bytes) -> Iterator[bytes]:
    """The lines of ``data`` one at a time (ended by LF, CR LF or CR), without their ends."""
    start = 0
    for end in _LINE_END.finditer(data):
        yield data[start:end.start()]
        start = end.end()
    yield data[start:]


def read(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices and triangles of OBJ ``data``.

    Lines are read one at a time (at most ``MAX_OBJ_LINE_BYTES`` each) and
    numbers gathered as 8-byte values, so memory stays proportional to the
    file; fans of polygons count against ``MAX_TRIANGLES`` as they are made.
    """
    if not data.strip():
        raise ExchangeError("the file is empty", "file")
    if b"\x00" in data[:65536]:
        raise ExchangeError("not an OBJ file: it contains binary data", "file")
    coordinates = array("d")
    corners = array("q")
    for number, line in enumerate(_lines(data), start=1):
        if len(line) > MAX_OBJ_LINE_BYTES:
            raise ExchangeError(f"OBJ line {number} is longer than {MAX_OBJ_LINE_BYTES} bytes", "file")
        parts = line.split()
        if not parts:
            continue
        if parts[0] == b"v":
            try:
                coordinates.extend((float(parts[1]), float(parts[2]), float(parts[3])))
            except (IndexError, ValueError):
                raise ExchangeError(f"OBJ line {number}: a vertex needs three numbers", "file") from None
        elif parts[0] == b"f":
            if len(parts) < 4:
                raise ExchangeError(f"OBJ line {number}: a face needs at least three vertices", "file")
            n = len(coordinates) // 3
            try:
                polygon = [int(p.split(b"/")[0]) for p in parts[1:]]
            except ValueError:
                raise ExchangeError(f"OBJ line {number}: face indices must be integers", "file") from None
            # 1-based, or negative: relative to the vertices read so far
            resolved = [c - 1 if c > 0 else n + c for c in polygon]
            if 0 in polygon or min(resolved) < 0 or max(resolved) >= n:
                raise ExchangeError(f"OBJ line {number}: face index out of range (1..{n})", "file")
            if len(corners) // 3 + len(resolved) - 2 > MAX_TRIANGLES:
                raise ExchangeError(f"the OBJ file holds more than {MAX_TRIANGLES} triangles", "file")
            for k in range(1, len(resolved) - 1):
                corners.extend((resolved[0], resolved[k], resolved[k + 1]))
    if not corners:
        raise ExchangeError("the OBJ file holds no faces", "file")
    vertices = np.frombuffer(coordinates, dtype=np.float64).reshape(-1, 3).copy()
    if not np.all(np.isfinite(vertices)):
        raise ExchangeError("the OBJ file has non-finite coordinates", "file")
    return vertices, np.frombuffer(corners, dtype=np.int64).reshape(-1, 3).copy()


def write_file(scene: MeshScene, options: ExportOptions) -> Written:
    mesh, model = scene.flat, scene.model
    return Written(write(mesh, model.name))


HANDLERS = {"obj": Handler("mesh", read=read, write=write_file)}
