"""Wavefront OBJ: ``v`` / ``vn`` / ``f a//a b//b c//c``, millimetres, exact decimal coordinates.

Export writes every instance placed, one ``o`` object per instance named like
its node, and its colours as ``usemtl`` groups of a companion MTL file
(``mtllib`` on the second line; see :func:`write_file`).

Import accepts polygons (triangulated as fans), ``v/vt/vn`` index forms and
negative (relative) indices; materials and texture coordinates are ignored (an uploaded OBJ comes
without its MTL file). A file of several ``o`` objects (or, without any, several ``g`` groups) is read
as a tree (:func:`read_scene`): one part per object, named like it, under a root.
"""

from __future__ import annotations

import io
from array import array
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from service.budget import MAX_TRIANGLES
from service.errors import ExchangeError
from service.mesh import MeshData
from service.model import Color

from .registry import Handler, Written
from .scene import MeshScene, ReadNode, ReadPart, SceneRead, triangle_colors

if TYPE_CHECKING:
    from .formats import ExportOptions

#: Longest OBJ line read (bytes): a polygon of some 100,000 corners. A longer line
#: would be split into that many Python objects at once.
MAX_OBJ_LINE_BYTES = 1024**2

#: Bytes of OBJ split into lines at a time (see :func:`_lines`).
LINES_CHUNK = 8 * 1024**2


#: The ``mtllib`` line the writer puts first; :func:`with_material_library` names the file it refers to.
MTLLIB = "mtllib "


def _one_line(name: str) -> str:
    """A name on one OBJ line (``o``, ``usemtl``): whitespace runs become one space."""
    return " ".join(name.split()) or "knotwork"


def material_name(color: Color) -> str:
    """The MTL material of an sRGB colour: ``color_rrggbb``."""
    return "color_" + "".join(f"{round(c * 255):02x}" for c in color)


def material_library(colors: Sequence[Color]) -> bytes:
    """MTL text with one material per colour: ``Kd`` the sRGB colour, no specular highlight."""
    lines = ["# Knotwork MTL"]
    for color in colors:
        lines += [f"newmtl {material_name(color)}", "Kd {:.6g} {:.6g} {:.6g}".format(*color), "Ks 0 0 0", "d 1",
                  "illum 1"]
    return ("\n".join(lines) + "\n").encode("utf-8")


def write(mesh: MeshData, name: str, objects: Sequence[tuple[str, Sequence[tuple[Color | None, NDArray[np.int64]]]]]
          | None = None, library: str | None = None) -> bytes:
    """OBJ text of ``mesh`` with vertex normals when it has them.

    ``objects``: ``(name, [(colour, triangle indices of mesh)...])`` of each ``o`` block, in order,
    each colour group after ``usemtl color_rrggbb`` (none for a colourless group); None writes one
    object named ``name``. ``library``: the MTL file named by the ``mtllib`` line (None: no line).
    """
    buffer = io.StringIO()
    buffer.write("# Knotwork OBJ, millimetres\n")
    if library is not None:
        buffer.write(f"{MTLLIB}{library}\n")
    np.savetxt(buffer, mesh.vertices, fmt="v %.17g %.17g %.17g")
    faces = mesh.triangles + 1
    if mesh.normals is not None:
        np.savetxt(buffer, mesh.normals, fmt="vn %.9g %.9g %.9g")
        rows, fmt = np.repeat(faces, 2, axis=1), "f %d//%d %d//%d %d//%d"
    else:
        rows, fmt = faces, "f %d %d %d"
    for object_name, groups in objects if objects is not None else [
            (name, [(None, np.arange(faces.shape[0], dtype=np.int64))])]:
        buffer.write(f"o {_one_line(object_name)}\n")
        for color, triangles in groups:
            if color is not None:
                buffer.write(f"usemtl {material_name(color)}\n")
            if triangles.size:
                np.savetxt(buffer, rows[triangles], fmt=fmt)
    return buffer.getvalue().encode("utf-8")


def with_material_library(data: bytes, library: str) -> bytes:
    """OBJ ``data`` (from :func:`write`) with its ``mtllib`` line naming ``library`` (the CLI's ``a.mtl``)."""
    head, sep, rest = data.partition(b"\n")
    second, sep2, tail = rest.partition(b"\n")
    if not second.startswith(MTLLIB.encode()):
        return data
    return head + sep + (MTLLIB + library).encode("utf-8") + sep2 + tail


def _lines(data: bytes) -> Iterator[bytes]:
    """The lines of ``data`` one at a time (ended by LF, CR LF or CR), without their ends.

    Split ``LINES_CHUNK`` bytes at a time (each piece ends just after an LF, so no CR LF is cut),
    so the line objects of one piece only exist at once.
    """
    start = 0
    while start < len(data):
        cut = data.find(b"\n", start + LINES_CHUNK)
        end = len(data) if cut < 0 else cut + 1
        yield from data[start:end].splitlines()
        start = end


def read(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices and triangles of OBJ ``data``.

    Lines are read one at a time (at most ``MAX_OBJ_LINE_BYTES`` each) and
    numbers gathered as 8-byte values, so memory stays proportional to the
    file; fans of polygons count against ``MAX_TRIANGLES`` as they are made.
    """
    vertices, triangles, _, _ = _parse(data)
    return vertices, triangles


def read_scene(data: bytes) -> SceneRead | None:
    """The objects of OBJ ``data`` as a tree: each ``o`` object (else each ``g`` group) one part and node.

    Parsed and checked as :func:`read` parses it; each part keeps the vertices its triangles use.
    None when the file has fewer than two objects with faces (it is then read flat, as one part).
    """
    vertices, triangles, owner, names = _parse(data)
    used = np.unique(owner)
    if used.shape[0] < 2:
        return None
    parts: list[ReadPart] = []
    nodes: list[ReadNode] = [ReadNode(None, np.eye(4), children=tuple(range(1, used.shape[0] + 1)))]
    for k, index in enumerate(used.tolist()):
        mine = triangles[owner == index]
        kept, local = np.unique(mine, return_inverse=True)
        parts.append(ReadPart(names[index], vertices[kept], local.reshape(-1, 3).astype(np.int64)))
        nodes.append(ReadNode(names[index], np.eye(4), part=k))
    return SceneRead(tuple(nodes), tuple(parts))


def _parse(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], list[str | None]]:
    """Vertices, triangles, each triangle's object (an index into the names) and the objects' names."""
    if not data.strip():
        raise ExchangeError("the file is empty", "file")
    if b"\x00" in data[:65536]:
        raise ExchangeError("not an OBJ file: it contains binary data", "file")
    coordinates = array("d")
    corners = array("q")
    owners = array("q")
    # Objects ("o") name the parts; groups ("g") only in a file without objects.
    names: list[str | None] = [None]
    current = 0
    has_objects = False
    triangles_read = 0
    for number, line in enumerate(_lines(data), start=1):
        if len(line) > MAX_OBJ_LINE_BYTES:
            raise ExchangeError(f"OBJ line {number} is longer than {MAX_OBJ_LINE_BYTES} bytes", "file")
        parts = line.split()
        if not parts:
            continue
        keyword = parts[0]
        if keyword == b"v":
            try:
                coordinates.extend((float(parts[1]), float(parts[2]), float(parts[3])))
            except (IndexError, ValueError):
                raise ExchangeError(f"OBJ line {number}: a vertex needs three numbers", "file") from None
        elif keyword == b"f":
            if len(parts) < 4:
                raise ExchangeError(f"OBJ line {number}: a face needs at least three vertices", "file")
            n = len(coordinates) // 3
            try:
                polygon = [int(p.split(b"/", 1)[0]) for p in parts[1:]]
            except ValueError:
                raise ExchangeError(f"OBJ line {number}: face indices must be integers", "file") from None
            # 1-based, or negative: relative to the vertices read so far
            resolved = [c - 1 if c > 0 else n + c for c in polygon]
            if 0 in polygon or min(resolved) < 0 or max(resolved) >= n:
                raise ExchangeError(f"OBJ line {number}: face index out of range (1..{n})", "file")
            if len(resolved) == 3:
                if triangles_read >= MAX_TRIANGLES:
                    raise ExchangeError(f"the OBJ file holds more than {MAX_TRIANGLES} triangles", "file")
                corners.extend(resolved)
                owners.append(current)
                triangles_read += 1
                continue
            if triangles_read + len(resolved) - 2 > MAX_TRIANGLES:
                raise ExchangeError(f"the OBJ file holds more than {MAX_TRIANGLES} triangles", "file")
            for k in range(1, len(resolved) - 1):
                corners.extend((resolved[0], resolved[k], resolved[k + 1]))
                owners.append(current)
            triangles_read += len(resolved) - 2
        elif parts[0] == b"o" or (parts[0] == b"g" and not has_objects):
            if parts[0] == b"o" and not has_objects:
                has_objects = True
                names, current = [None], 0
                owners = array("q", bytes(len(owners) * 8))  # faces before the first object: the unnamed one
            name = line.split(maxsplit=1)[1].decode("utf-8", "replace") if len(parts) > 1 else None
            names.append(name)
            current = len(names) - 1
    if not corners:
        raise ExchangeError("the OBJ file holds no faces", "file")
    vertices = np.frombuffer(coordinates, dtype=np.float64).reshape(-1, 3).copy()
    if not np.all(np.isfinite(vertices)):
        raise ExchangeError("the OBJ file has non-finite coordinates", "file")
    triangles = np.frombuffer(corners, dtype=np.int64).reshape(-1, 3).copy()
    return vertices, triangles, np.frombuffer(owners, dtype=np.int64).copy(), names


def write_file(scene: MeshScene, options: ExportOptions) -> Written:
    """:func:`write`: one ``o`` object per placed instance (named like its node), a ``usemtl`` per colour.

    With colours, the MTL text is the companion ``"mtl"`` (:attr:`Written.companions`) and the
    OBJ's ``mtllib`` line names ``<document name>.mtl`` (the CLI renames both after its output).
    """
    mesh, model = scene.flat, scene.model
    objects = []
    colors: dict[Color, None] = {}
    for piece in scene.pieces():
        groups = [(color, triangles + piece.triangles.start)
                  for color, triangles in triangle_colors(piece.instance.part, piece.mesh, piece.instance.color)]
        colors.update((color, None) for color, _ in groups if color is not None)
        objects.append((model.node(piece.instance.path[-1]).name, groups))
    if not colors:
        return Written(write(mesh, model.name, None if model.is_single else objects))
    library = _one_line(model.name).replace(" ", "_").replace("/", "_") + ".mtl"
    return Written(write(mesh, model.name, objects, library), companions={"mtl": material_library(list(colors))})


HANDLERS = {"obj": Handler("mesh", read=read, write=write_file, read_scene=read_scene)}
