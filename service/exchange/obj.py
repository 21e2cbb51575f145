"""Wavefront OBJ: ``v`` / ``vn`` / ``f a//a b//b c//c``, millimetres, exact decimal coordinates.

Import accepts polygons (triangulated as fans), ``v/vt/vn`` index forms and
negative (relative) indices; materials and texture coordinates are ignored.
"""

from __future__ import annotations

import io

import numpy as np
from numpy.typing import NDArray

from service.occ.meshing import MeshData

from .errors import ExchangeError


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


def read(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices and triangles of OBJ ``data``."""
    if not data.strip():
        raise ExchangeError("the file is empty", "file")
    if b"\x00" in data[:65536]:
        raise ExchangeError("not an OBJ file: it contains binary data", "file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    vertices: list[list[float]] = []
    triangles: list[tuple[int, int, int]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            try:
                vertices.append([float(parts[1]), float(parts[2]), float(parts[3])])
            except (IndexError, ValueError):
                raise ExchangeError(f"OBJ line {number}: a vertex needs three numbers", "file") from None
        elif parts[0] == "f":
            if len(parts) < 4:
                raise ExchangeError(f"OBJ line {number}: a face needs at least three vertices", "file")
            try:
                corners = [int(p.split("/")[0]) for p in parts[1:]]
            except ValueError:
                raise ExchangeError(f"OBJ line {number}: face indices must be integers", "file") from None
            n = len(vertices)
            resolved = [c - 1 if c > 0 else n + c for c in corners]
            if any(c < 0 or c >= n for c in resolved) or 0 in corners:
                raise ExchangeError(f"OBJ line {number}: face index out of range (1..{n})", "file")
            for k in range(1, len(resolved) - 1):
                triangles.append((resolved[0], resolved[k], resolved[k + 1]))
    if not triangles:
        raise ExchangeError("the OBJ file holds no faces", "file")
    array = np.array(vertices, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise ExchangeError("the OBJ file has non-finite coordinates", "file")
    return array, np.array(triangles, dtype=np.int64)
