"""STL: binary (default) and ASCII; millimetres, facet normals from the right-hand rule.

Binary STL stores float32 coordinates, so writing rounds each vertex by at
most ``|x| * 2**-24``; the exporter adds that bound to the reported deviation.
"""

from __future__ import annotations

import io
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from service.errors import ExchangeError
from service.mesh import MeshData, float32_rounding

from .registry import Handler, Written

if TYPE_CHECKING:
    from .formats import ExportOptions
    from .scene import MeshScene

_FACET = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
_NUMBER = rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
#: Bytes of ASCII STL parsed at a time (see :func:`_ascii_vertices`).
ASCII_CHUNK = 8 * 1024**2
_VERTEX = re.compile(rb"vertex\s+(" + _NUMBER + rb")\s+(" + _NUMBER + rb")\s+(" + _NUMBER + rb")")


def facet_normals(corners: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit normals of triangles ``corners`` ((m, 3, 3)); zero for degenerate ones."""
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    return cross / np.where(length == 0.0, 1.0, length)


def _solid_name(name: str) -> str:
    """ASCII STL is ASCII, and its solid name one word: other characters become '?', spaces '_'."""
    return re.sub(r"\s+", "_", name.strip()).encode("ascii", "replace").decode("ascii") or "knotwork"


def write(mesh: MeshData, name: str, ascii: bool = False,
          solids: Sequence[tuple[str, slice]] | None = None) -> bytes:
    """STL bytes of ``mesh`` (binary unless ``ascii``).

    ``solids`` (ASCII only): ``(name, triangle range)`` of each ``solid ... endsolid`` block, in
    order and covering every triangle; None writes one solid named ``name``.
    """
    corners = mesh.vertices[mesh.triangles]
    normals = facet_normals(corners)
    if ascii:
        rows = np.concatenate((normals, corners.reshape(-1, 9)), axis=1)
        template = ("facet normal %.9g %.9g %.9g\n outer loop\n  vertex %.17g %.17g %.17g\n"
                    "  vertex %.17g %.17g %.17g\n  vertex %.17g %.17g %.17g\n endloop\nendfacet")
        buffer = io.StringIO()
        for solid, triangles in solids if solids is not None else [(name, slice(0, rows.shape[0]))]:
            safe = _solid_name(solid)
            buffer.write(f"solid {safe}\n")
            if triangles.stop > triangles.start:
                np.savetxt(buffer, rows[triangles], fmt=template)
            buffer.write(f"endsolid {safe}\n")
        return buffer.getvalue().encode("ascii")
    facets = np.zeros(corners.shape[0], dtype=_FACET)
    facets["normal"] = normals
    facets["vertices"] = corners
    header = f"binary STL, Knotwork, {name}".encode("ascii", "replace")[:80].ljust(80, b" ")
    return header + np.uint32(corners.shape[0]).tobytes() + facets.tobytes()


def _ascii_vertices(data: bytes) -> NDArray[np.float64]:
    """``(n, 3)`` coordinates of every ``vertex x y z`` of ASCII STL ``data``.

    Read ``ASCII_CHUNK`` bytes at a time (each piece ends where a ``vertex``
    keyword starts, so no match is cut), so the regex's Python objects (some
    fifteen times the text they match) exist for one piece only.
    """
    pieces = [np.empty((0, 3))]
    start = 0
    while start < len(data):
        cut = data.find(b"vertex", start + ASCII_CHUNK)
        end = len(data) if cut < 0 else cut
        found = _VERTEX.findall(data, start, end)
        pieces.append(np.array(found, dtype=np.float64).reshape(-1, 3))
        start = end
    return np.concatenate(pieces)


def read(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (welded later) and triangles of STL ``data``, binary or ASCII.

    Binary is recognised by its size (84 + 50 n bytes for the n triangles its
    header declares), ASCII by ``solid`` ... ``facet`` ... ``vertex`` text.
    """
    if len(data) == 0:
        raise ExchangeError("the file is empty", "file")
    if len(data) >= 84:
        count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if 84 + 50 * count == len(data):
            if count == 0:
                raise ExchangeError("the STL file holds no triangles", "file")
            facets = np.frombuffer(data, dtype=_FACET, count=count, offset=84)
            vertices = facets["vertices"].reshape(-1, 3).astype(np.float64)
            if not np.all(np.isfinite(vertices)):
                raise ExchangeError("the STL file has non-finite coordinates", "file")
            return vertices, np.arange(vertices.shape[0], dtype=np.int64).reshape(-1, 3)
    head = data[:1024].lstrip()
    if not head.lower().startswith(b"solid"):
        if len(data) >= 84:
            count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
            raise ExchangeError(
                f"not an STL file: a binary STL declaring {count} triangles would be {84 + 50 * count} bytes, "
                f"this one is {len(data)} (truncated or not STL)", "file")
        raise ExchangeError("not an STL file (too short for binary, no 'solid' for ASCII)", "file")
    values = _ascii_vertices(data)
    if values.shape[0] == 0 or values.shape[0] % 3:
        raise ExchangeError("not a valid ASCII STL file: no facets, or a facet without three vertices", "file")
    if data.count(b"endfacet") * 3 != values.shape[0]:
        raise ExchangeError("not a valid ASCII STL file: truncated (facets and vertices do not match)", "file")
    if not np.all(np.isfinite(values)):
        raise ExchangeError("the STL file has non-finite coordinates", "file")
    return values, np.arange(values.shape[0], dtype=np.int64).reshape(-1, 3)


def write_file(scene: MeshScene, options: ExportOptions) -> Written:
    """:func:`write`: ASCII STL has one solid per placed instance (named like its node); binary STL rounds
    coordinates to float32 (measured)."""
    mesh, model = scene.flat, scene.model
    solids = None
    if options.ascii and not model.is_single:
        solids = [(model.node(p.instance.path[-1]).name, p.triangles) for p in scene.pieces()]
    data = write(mesh, model.name, options.ascii, solids)
    return Written(data, rounding=0.0 if options.ascii else float32_rounding(mesh.vertices))


HANDLERS = {"stl": Handler("mesh", read=read, write=write_file)}
