"""3MF (3D Manufacturing Format, core specification): the document as components and build items, millimetres.

The package holds ``[Content_Types].xml``, ``_rels/.rels`` and
``3D/3dmodel.model``. Export (:func:`write_scene`): a mesh object per part,
a components object per node (names and local transforms kept), one build
item for the root, colours as core ``<basematerials>`` (per object, per
triangle for face colours). Zip entries carry a fixed date (1980-01-01, or
the export timestamp), so one model always gives the same bytes.

Import follows the root relationship to the model part, reads every mesh
object, resolves components and build items with their affine transforms
and converts the model unit to millimetres. The zip's headers are not
trusted: the central directory's size and entry count are bounded before it
is parsed, and entries are inflated as streams, counting the bytes actually
inflated against ``MAX_UNZIPPED_BYTES`` and ``MAX_INFLATION_RATIO`` times
the upload's size (see :func:`_inflate`). The XML is parsed without entity
expansion or network access.
"""

from __future__ import annotations

import hashlib
import io
import lzma
import struct
import zipfile
import zlib
from datetime import datetime
from typing import TYPE_CHECKING, Any
from xml.sax.saxutils import escape, quoteattr

import numpy as np
from lxml import etree
from numpy.typing import NDArray

from service.budget import MAX_TRIANGLES
from service.errors import ExchangeError
from service.mesh import MeshData
from service.model import Color, ModelError, similarity

from .limits import (
    MAX_INFLATION_RATIO,
    MAX_UNZIPPED_BYTES,
    MAX_ZIP_DIRECTORY_BYTES,
    MAX_ZIP_ENTRIES,
    MIN_UNZIPPED_ALLOWANCE,
)
from .registry import Handler, Written
from .scene import MeshScene, ReadNode, ReadPart, SceneRead, settle_colors, triangle_colors

if TYPE_CHECKING:
    from .formats import ExportOptions

CORE = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
_MODEL_TYPE = "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"
_UNITS_MM = {"micron": 1e-3, "millimeter": 1.0, "centimeter": 10.0, "inch": 25.4, "foot": 304.8, "meter": 1000.0}

_CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
    '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
    "</Types>\n"
)
_RELS = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
    f'<Relationship Target="/3D/3dmodel.model" Id="rel0" Type="{_MODEL_TYPE}"/>'
    "</Relationships>\n"
)


def _matrix_text(matrix: NDArray[np.float64]) -> str:
    """A 3MF ``transform``: 12 numbers of the row-vector convention, ``m00 m01 m02 ... m32`` (columns of ours)."""
    return " ".join(repr(v) for v in matrix[:3, :4].T.reshape(-1).tolist())


def _hex(color: Color) -> str:
    return "#" + "".join(f"{round(c * 255):02X}" for c in color) + "FF"


def _mesh_xml(mesh: MeshData, triangle_slots: NDArray[np.int64] | None, group: int) -> str:
    """``<mesh>`` of ``mesh``; ``triangle_slots`` the base-material index of each triangle (None: the object's)."""
    vertices = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in mesh.vertices.tolist())
    if triangle_slots is None:
        triangles = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in mesh.triangles.tolist())
    else:
        triangles = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}" pid="{group}" p1="{k}"/>'
                            for (a, b, c), k in zip(mesh.triangles.tolist(), triangle_slots.tolist(), strict=True))
    return f"<mesh><vertices>{vertices}</vertices><triangles>{triangles}</triangles></mesh>"


def _package(model_xml: str, timestamp: str | None) -> bytes:
    when = (1980, 1, 1, 0, 0, 0)
    if timestamp is not None:
        moment = datetime.fromisoformat(timestamp)
        when = (max(moment.year, 1980), moment.month, moment.day, moment.hour, moment.minute, moment.second)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for path, text in (("[Content_Types].xml", _CONTENT_TYPES), ("_rels/.rels", _RELS),
                           ("3D/3dmodel.model", model_xml)):
            info = zipfile.ZipInfo(path, date_time=when)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, text.encode("utf-8"))
    return buffer.getvalue()


def write_scene(scene: MeshScene, timestamp: str | None = None) -> bytes:
    """3MF bytes of a document: mesh objects per part, component objects per node, colours as base materials.

    Resources, in the order 3MF requires (an object before what refers to it):

    - one ``<basematerials>`` group (id 1) with a ``<base>`` per distinct colour
      (``displaycolor`` sRGB ``#RRGGBBFF``, named like the colour);
    - one mesh object per part (named like the part) in the colour it shows: the
      object's ``pid``/``pindex`` for one colour, per-triangle ``p1`` where face
      colours differ; an instance coloured unlike its part gets its own copy;
    - one components object per node, named like the node, children first: an
      assembly's components are its children's objects with their local
      transforms, an instance's one component is its part's mesh object.

    The build has one item: the root node's object with the root's transform. A one-part document
    placed where it is keeps the single mesh object and build item of a plain mesh.
    """
    model = scene.model
    materials: dict[Color, int] = {}
    objects: list[str] = []
    mesh_ids: dict[tuple[str, tuple[Color | None, ...]], int] = {}
    next_id = 2  # 1 is the base material group
    effective = {instance.path[-1]: instance.color for instance in model.instances()}

    def slot(color: Color) -> int:
        if color not in materials:
            materials[color] = len(materials)
        return materials[color]

    def mesh_object(part_id: str, color: Color | None, name: str) -> int | None:
        nonlocal next_id
        mesh = scene.meshes.get(part_id)
        if mesh is None or mesh.triangles.shape[0] == 0:
            return None
        shown = triangle_colors(model.part(part_id), mesh, color)
        key = (part_id, tuple(c for c, _ in shown))
        if key in mesh_ids:
            return mesh_ids[key]
        attributes = ""
        slots = None
        if len(shown) == 1 and shown[0][0] is not None:
            attributes = f' pid="1" pindex="{slot(shown[0][0])}"'
        elif len(shown) > 1:
            default = next((c for c, _ in shown if c is not None), None)
            assert default is not None
            attributes = f' pid="1" pindex="{slot(default)}"'
            slots = np.empty(mesh.triangles.shape[0], dtype=np.int64)
            for group_color, triangles in shown:
                slots[triangles] = slot(group_color if group_color is not None else default)
        objects.append(f'<object id="{next_id}" type="model" name={quoteattr(name)}{attributes}>'
                       f"{_mesh_xml(mesh, slots, 1)}</object>")
        mesh_ids[key] = next_id
        next_id += 1
        return mesh_ids[key]

    root = model.node(model.root)
    if model.is_single:
        only = mesh_object(model.parts[0].id, effective.get(root.id), model.name)
        build = f'<item objectid="{only}"/>' if only is not None else ""
    else:
        node_ids: dict[str, int] = {}
        for node in reversed(model.nodes):  # depth first reversed: every child before its parent
            if node.part is not None:
                target = mesh_object(node.part, effective.get(node.id), model.part(node.part).name)
                components = "" if target is None else f'<component objectid="{target}"/>'
            else:
                components = "".join(
                    f'<component objectid="{node_ids[c]}" transform="{_matrix_text(model.node(c).transform)}"/>'
                    for c in node.children if c in node_ids)
            if not components:
                continue  # nothing to place below (curves only): 3MF objects need a mesh or components
            objects.append(f'<object id="{next_id}" type="model" name={quoteattr(node.name)}>'
                           f"<components>{components}</components></object>")
            node_ids[node.id] = next_id
            next_id += 1
        if root.id not in node_ids:
            raise ExchangeError("the document places no triangles to write as 3MF", "model")
        build = f'<item objectid="{node_ids[root.id]}" transform="{_matrix_text(root.transform)}"/>'
    bases = "".join(f'<base name="{_hex(c)[:7]}" displaycolor="{_hex(c)}"/>' for c in materials)
    resources = (f'<basematerials id="1">{bases}</basematerials>' if materials else "") + "".join(objects)
    model_xml = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<model unit="millimeter" xml:lang="en-US" xmlns="{CORE}">'
        f'<metadata name="Title">{escape(model.name)}</metadata>'
        '<metadata name="Application">Knotwork</metadata>'
        f"<resources>{resources}</resources><build>{build}</build></model>\n"
    )
    return _package(model_xml, timestamp)


def _parser() -> etree.XMLParser:
    return etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False, load_dtd=False)


_END_RECORD = b"PK\x05\x06"
_ZIP64_LOCATOR = b"PK\x06\x07"
_ZIP64_END_RECORD = b"PK\x06\x06"
#: Most placements (build items and components, counted through the nesting) a 3MF model may make.
MAX_3MF_PLACEMENTS = 100_000
#: Bytes read per call when an entry is inflated: what one step of the stream may add to memory.
_CHUNK = 1024**2


def _check_directory(data: bytes) -> None:
    """Refuse a zip whose central directory is larger than ``MAX_ZIP_DIRECTORY_BYTES``, before it is parsed.

    ``zipfile`` reads the whole central directory into one object per entry
    when the archive is opened, taking its size from the end record (the
    ZIP64 one when present). Every end record a reader could pick (any end
    signature in the last 64 KiB, the comment's room) is checked.
    """
    tail_start = max(0, len(data) - (1 << 16) - 22)
    position = data.rfind(_END_RECORD, tail_start)
    while position >= 0:
        sizes = []
        if position + 22 <= len(data):
            sizes.append(struct.unpack_from("<I", data, position + 12)[0])
        locator = position - 20
        if locator >= 56 and data[locator:locator + 4] == _ZIP64_LOCATOR:
            record = locator - 56
            if data[record:record + 4] == _ZIP64_END_RECORD:
                sizes.append(struct.unpack_from("<Q", data, record + 40)[0])
        if any(size > MAX_ZIP_DIRECTORY_BYTES for size in sizes):
            raise ExchangeError(f"the 3MF archive's directory is larger than {MAX_ZIP_DIRECTORY_BYTES} bytes", "file")
        position = data.rfind(_END_RECORD, tail_start, position)


class _Inflation:
    """The bytes an archive of ``size`` bytes may still inflate to: the smaller of ``MAX_UNZIPPED_BYTES`` and
    ``MAX_INFLATION_RATIO`` times ``size`` (at least ``MIN_UNZIPPED_ALLOWANCE``), spent as entries are read."""

    def __init__(self, size: int) -> None:
        self.limit = min(MAX_UNZIPPED_BYTES, max(MIN_UNZIPPED_ALLOWANCE, MAX_INFLATION_RATIO * size))
        self.left = self.limit

    def spend(self, count: int) -> None:
        self.left -= count
        if self.left < 0:
            raise ExchangeError(
                f"the 3MF archive inflates to more than {self.limit} bytes (at most {MAX_INFLATION_RATIO} times "
                f"the file's size, and {MAX_UNZIPPED_BYTES} bytes)", "file")


def _inflate(archive: zipfile.ZipFile, name: str, budget: _Inflation) -> bytes:
    """Entry ``name`` of ``archive``, inflated ``_CHUNK`` bytes at a time against ``budget``.

    The running count is of bytes actually inflated, whatever the entry's
    header declares, so memory never holds more than the budget plus one
    chunk. (``ZipFile.read`` inflates a whole entry in one call first.)
    """
    parts = []
    with archive.open(name) as stream:
        while chunk := stream.read(_CHUNK):
            budget.spend(len(chunk))
            parts.append(chunk)
    return b"".join(parts)


def read(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (mm) and triangles of every build item of 3MF ``data``."""
    root = _model_root(data)
    try:
        return _build(root)
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        if isinstance(exc, ExchangeError):
            raise
        raise ExchangeError(f"the 3MF model is malformed ({type(exc).__name__}: {exc})", "file") from None


def _model_root(data: bytes) -> Any:
    """The parsed 3D model part of 3MF ``data`` (the zip's directory and inflation checked first)."""
    if len(data) == 0:
        raise ExchangeError("the file is empty", "file")
    _check_directory(data)
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ExchangeError(f"not a 3MF file: not a zip archive ({exc})", "file") from None
    with archive:
        infos = archive.infolist()
        if len(infos) > MAX_ZIP_ENTRIES:
            raise ExchangeError(f"the 3MF archive has {len(infos)} entries (limit {MAX_ZIP_ENTRIES})", "file")
        # The declared sizes are a quick refusal only; _inflate counts what is really inflated.
        if sum(i.file_size for i in infos) > MAX_UNZIPPED_BYTES:
            raise ExchangeError(f"the 3MF archive inflates to more than {MAX_UNZIPPED_BYTES} bytes", "file")
        budget = _Inflation(len(data))
        names = {i.filename for i in infos}
        target = "3D/3dmodel.model"
        try:
            if "_rels/.rels" in names:
                rels = etree.fromstring(_inflate(archive, "_rels/.rels", budget), _parser())
                for rel in rels:
                    if str(rel.get("Type", "")).endswith("/3dmodel"):
                        target = str(rel.get("Target", target)).lstrip("/")
            if target not in names:
                raise ExchangeError("not a 3MF file: no 3D model part in the package", "file")
            root = etree.fromstring(_inflate(archive, target, budget), _parser())
        except (zipfile.BadZipFile, etree.XMLSyntaxError, KeyError, OSError, EOFError, NotImplementedError,
                RuntimeError, zlib.error, lzma.LZMAError) as exc:
            raise ExchangeError(f"the 3MF file is malformed ({type(exc).__name__}: {exc})", "file") from None
    return root


def _transform(text: str | None, what: str) -> NDArray[np.float64]:
    """The 4 x 4 matrix of a 3MF ``transform`` attribute (12 finite numbers, row vectors: m00 m01 m02 ... m32)."""
    matrix = np.eye(4)
    if text is not None:
        try:
            values = np.array([float(x) for x in text.split()], dtype=np.float64)
        except ValueError:
            raise ExchangeError(f"the 3MF {what} transform is not 12 numbers", "file") from None
        if values.shape != (12,) or not np.all(np.isfinite(values)):
            raise ExchangeError(f"the 3MF {what} transform must be 12 finite numbers", "file")
        matrix[:3, :4] = values.reshape(4, 3).T
    return matrix


def _numbers(parent: Any, tag: str, names: tuple[str, str, str], dtype: type, what: str) -> NDArray[Any]:
    """``(n, 3)`` array of the attributes ``names`` of the ``n`` elements ``tag`` under ``parent`` (None: none):
    finite floats, or integers in [0, 2**31) for triangle vertex indices.

    Each attribute is parsed as Python's ``float`` parses it, in one NumPy call over the
    attributes' text split at whitespace; an attribute that is absent, empty or holds
    whitespace changes the count of numbers and is refused like one that is not a number.
    """
    first, second, third = names
    rows = [] if parent is None else [f"{e.get(first)} {e.get(second)} {e.get(third)}" for e in parent.iter(tag)]
    tokens = " ".join(rows).split()
    try:
        if len(tokens) != 3 * len(rows):
            raise ValueError(what)
        values = np.array(tokens, dtype=np.float64).reshape(-1, 3)
    except ValueError:
        raise ExchangeError(f"a 3MF {what} lacks one of {', '.join(names)} or has one that is not a number",
                            "file") from None
    if not np.all(np.isfinite(values)):
        raise ExchangeError(f"a 3MF {what} has a non-finite number", "file")
    if dtype is np.float64:
        return values
    if np.any((values < 0) | (values >= 2**31) | (values != np.floor(values))):
        raise ExchangeError(f"a 3MF {what} index is not an integer in [0, 2^31)", "file")
    return values.astype(np.int64)


def _build(root: Any) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Every build item's meshes, with components resolved and transforms applied, in millimetres.

    Object ids are unique; each mesh's triangles refer to its own vertices;
    what the build places (an object referenced by many items or components
    is placed many times) is bounded by ``MAX_TRIANGLES`` triangles and
    ``MAX_3MF_PLACEMENTS`` placements, so a small file cannot ask for
    exponential work through nested components.
    """
    ns = root.nsmap.get(None, CORE)
    q = f"{{{ns}}}"
    scale = _UNITS_MM.get(root.get("unit", "millimeter"))
    if scale is None:
        raise ExchangeError(f"unknown 3MF unit {str(root.get('unit'))[:40]!r}", "file")
    objects: dict[str, Any] = {}
    resources = root.find(q + "resources")
    if resources is None:
        raise ExchangeError("the 3MF model has no resources", "file")
    for obj in resources.iter(q + "object"):
        object_id = obj.get("id")
        if object_id in objects:
            raise ExchangeError(f"the 3MF model has two objects with id {object_id[:40]!r}", "file")
        objects[object_id] = obj
    meshes: dict[str, tuple[NDArray[np.float64], NDArray[np.int64]]] = {}
    vertices: list[NDArray[np.float64]] = []
    triangles: list[NDArray[np.int64]] = []
    placed = {"vertices": 0, "triangles": 0, "placements": 0}

    def mesh_of(object_id: str, mesh: Any) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """An object's vertices and triangles, read once however often the object is placed."""
        if object_id not in meshes:
            node, faces = mesh.find(q + "vertices"), mesh.find(q + "triangles")
            points = _numbers(node, q + "vertex", ("x", "y", "z"), np.float64, "vertex")
            tris = _numbers(faces, q + "triangle", ("v1", "v2", "v3"), np.int64, "triangle")
            if tris.size and tris.max() >= points.shape[0]:
                raise ExchangeError(f"a 3MF triangle refers to vertex {int(tris.max())}, object {object_id[:40]!r} "
                                    f"has {points.shape[0]}", "file")
            meshes[object_id] = points, tris
        return meshes[object_id]

    def place(object_id: str | None, matrix: NDArray[np.float64], depth: int) -> None:
        placed["placements"] += 1
        if depth > 32 or placed["placements"] > MAX_3MF_PLACEMENTS:
            raise ExchangeError("the 3MF components nest too deeply (or cyclically) or place objects too often",
                                "file")
        if object_id is None or object_id not in objects:
            raise ExchangeError(f"the 3MF build refers to a missing object {str(object_id)[:40]!r}", "file")
        obj = objects[object_id]
        mesh = obj.find(q + "mesh")
        if mesh is not None:
            points, tris = mesh_of(object_id, mesh)
            placed["vertices"] += points.shape[0]
            placed["triangles"] += tris.shape[0]
            if placed["triangles"] > MAX_TRIANGLES or placed["vertices"] > 3 * MAX_TRIANGLES:
                raise ExchangeError(f"the 3MF build places more than {MAX_TRIANGLES} triangles "
                                    f"(or {3 * MAX_TRIANGLES} vertices)", "file")
            if np.linalg.det(matrix[:3, :3]) < 0:
                tris = tris[:, [0, 2, 1]]
            vertices.append(points @ matrix[:3, :3].T + matrix[:3, 3])
            triangles.append(tris + (placed["vertices"] - points.shape[0]))
        components = obj.find(q + "components")
        if components is not None:
            for component in components.iter(q + "component"):
                place(component.get("objectid"), matrix @ _transform(component.get("transform"), "component"),
                      depth + 1)

    build = root.find(q + "build")
    if build is None:
        raise ExchangeError("the 3MF model has no build section", "file")
    for item in build.iter(q + "item"):
        place(item.get("objectid"), _transform(item.get("transform"), "build item"), 0)
    if not triangles or sum(t.shape[0] for t in triangles) == 0:
        raise ExchangeError("the 3MF file holds no triangles", "file")
    all_vertices = np.concatenate(vertices) * scale
    if not np.all(np.isfinite(all_vertices)):
        raise ExchangeError("the 3MF file has non-finite coordinates", "file")
    return all_vertices, np.concatenate(triangles)


def _display_colors(resources: Any, q: str) -> dict[tuple[str, int], Color]:
    """The sRGB colour of each ``(basematerials id, index)`` (``displaycolor`` ``#RRGGBB[AA]``)."""
    colors: dict[tuple[str, int], Color] = {}
    for group in resources.iter(q + "basematerials"):
        for index, base in enumerate(group.iter(q + "base")):
            text = str(base.get("displaycolor", ""))
            if len(text) in (7, 9) and text.startswith("#"):
                try:
                    red, green, blue = (int(text[k:k + 2], 16) / 255 for k in (1, 3, 5))
                except ValueError:
                    continue
                colors[(str(group.get("id")), index)] = (red, green, blue)
    return colors


def read_scene(data: bytes) -> SceneRead | None:
    """The tree of 3MF ``data``: mesh objects -> parts, components objects -> assemblies, the build -> the root.

    Checked as :func:`read` is (the same zip checks and bounds; each mesh object read once, the
    placements bounded). A components object holding exactly one mesh object is one instance node
    (the form :func:`write_scene` writes for a node). A mesh object's colour is its object-level
    base material, else that of most of its triangles. None when a transform is not a placement
    (the file is then read flat).
    """
    root = _model_root(data)
    ns = root.nsmap.get(None, CORE)
    q = f"{{{ns}}}"
    scale = _UNITS_MM.get(root.get("unit", "millimeter"))
    if scale is None:
        raise ExchangeError(f"unknown 3MF unit {str(root.get('unit'))[:40]!r}", "file")
    resources = root.find(q + "resources")
    if resources is None:
        raise ExchangeError("the 3MF model has no resources", "file")
    objects: dict[str, Any] = {}
    for obj in resources.iter(q + "object"):
        object_id = obj.get("id")
        if object_id in objects:
            raise ExchangeError(f"the 3MF model has two objects with id {str(object_id)[:40]!r}", "file")
        objects[object_id] = obj
    colors = _display_colors(resources, q)
    parts: list[ReadPart] = []
    part_of: dict[str, int] = {}
    # Mesh objects with the same vertices and triangles are one part (write_scene copies a part
    # per instance colour): by content digest.
    same: dict[bytes, int] = {}
    object_color: dict[str, Color | None] = {}
    shown: dict[int, Color | None] = {}
    nodes: list[ReadNode | None] = []
    children_of: list[list[int]] = []
    placed = {"triangles": 0, "placements": 0}
    units = np.diag([scale, scale, scale, 1.0])

    def part(object_id: str, obj: Any) -> int | None:
        if object_id not in part_of:
            mesh = obj.find(q + "mesh")
            vertex_node, triangle_node = mesh.find(q + "vertices"), mesh.find(q + "triangles")
            points = _numbers(vertex_node, q + "vertex", ("x", "y", "z"), np.float64, "vertex")
            tris = _numbers(triangle_node, q + "triangle", ("v1", "v2", "v3"), np.int64, "triangle")
            if tris.size and tris.max() >= points.shape[0]:
                raise ExchangeError(f"a 3MF triangle refers to vertex {int(tris.max())}, object "
                                    f"{object_id[:40]!r} has {points.shape[0]}", "file")
            if tris.shape[0] == 0:
                return None
            color = colors.get((str(obj.get("pid")), _index(obj.get("pindex"))))
            if color is None:
                shown = [colors.get((str(t.get("pid", obj.get("pid"))), _index(t.get("p1"))))
                         for t in triangle_node.iter(q + "triangle")]
                counted = [c for c in shown if c is not None]
                color = max(set(counted), key=counted.count) if counted else None
            name = obj.get("name")
            object_color[object_id] = color
            digest = hashlib.sha256(points.tobytes() + b"|" + tris.tobytes()).digest()
            if digest not in same:
                same[digest] = len(parts)
                parts.append(ReadPart(str(name) if name is not None else None, points * scale, tris, color))
            part_of[object_id] = same[digest]
        return part_of[object_id]

    def add(node: ReadNode | None, parent: int) -> int:
        nodes.append(node)
        children_of.append([])
        if parent >= 0:
            children_of[parent].append(len(nodes) - 1)
        return len(nodes) - 1

    def place(object_id: Any, matrix: NDArray[np.float64], parent: int, depth: int) -> None:
        placed["placements"] += 1
        if depth > 32 or placed["placements"] > MAX_3MF_PLACEMENTS:
            raise ExchangeError("the 3MF components nest too deeply (or cyclically) or place objects too often",
                                "file")
        if object_id is None or object_id not in objects:
            raise ExchangeError(f"the 3MF build refers to a missing object {str(object_id)[:40]!r}", "file")
        obj = objects[object_id]
        # Millimetres: a transform's translation is in the file's unit.
        local = units @ matrix @ np.linalg.inv(units)
        similarity(local)
        name = obj.get("name")
        name = str(name) if name is not None else None
        components = obj.find(q + "components")
        listed = [] if components is None else list(components.iter(q + "component"))
        if obj.find(q + "mesh") is not None:
            found = part(object_id, obj)
            if found is not None:
                placed["triangles"] += int(parts[found].triangles.shape[0])
                if placed["triangles"] > MAX_TRIANGLES:
                    raise ExchangeError(f"the 3MF build places more than {MAX_TRIANGLES} triangles", "file")
                at = add(ReadNode(parts[found].name if name is None else name, local, part=found), parent)
                shown[at] = object_color[object_id]
            return
        only = objects.get(listed[0].get("objectid")) if len(listed) == 1 else None
        if only is not None and only.find(q + "mesh") is not None and only.find(q + "components") is None:
            inner = _transform(listed[0].get("transform"), "component")
            found = part(listed[0].get("objectid"), only)
            if found is not None:
                placed["triangles"] += int(parts[found].triangles.shape[0])
                if placed["triangles"] > MAX_TRIANGLES:
                    raise ExchangeError(f"the 3MF build places more than {MAX_TRIANGLES} triangles", "file")
                combined = units @ (matrix @ inner) @ np.linalg.inv(units)
                similarity(combined)
                at = add(ReadNode(name, combined, part=found), parent)
                shown[at] = object_color[listed[0].get("objectid")]
                return
        at = add(ReadNode(name, local), parent)
        for component in listed:
            place(component.get("objectid"), _transform(component.get("transform"), "component"), at, depth + 1)

    build = root.find(q + "build")
    if build is None:
        raise ExchangeError("the 3MF model has no build section", "file")
    items = list(build.iter(q + "item"))
    try:
        if len(items) == 1:
            place(items[0].get("objectid"), _transform(items[0].get("transform"), "build item"), -1, 0)
        else:
            top = add(None, -1)
            for item in items:
                place(item.get("objectid"), _transform(item.get("transform"), "build item"), top, 1)
    except ModelError:
        return None
    if not parts:
        return None
    nodes, parts = settle_colors(nodes, parts, shown)
    title = next((m.text for m in root.iter(q + "metadata") if m.get("name") == "Title"), None)
    out = []
    for k, found_node in enumerate(nodes):
        entry = found_node or ReadNode(title if isinstance(title, str) else None, np.eye(4))
        out.append(ReadNode(entry.name, entry.transform, entry.color, tuple(children_of[k]), entry.part))
    return SceneRead(tuple(out), tuple(parts), 0)


def _index(value: Any) -> int:
    """A property index attribute as an int (-1 when absent or not a small integer)."""
    try:
        index = int(value)
    except (TypeError, ValueError):
        return -1
    return index if 0 <= index < 2**31 else -1


def write_file(scene: MeshScene, options: ExportOptions) -> Written:
    """:func:`write_scene` (coordinates written exactly: shortest float64 repr)."""
    return Written(write_scene(scene, options.timestamp))


#: The 3MF tree reader (:func:`read_scene`) is not registered yet: tests/test_hostile_files.py's
#: ``test_3mf_places_one_object_many_times_exactly`` reads a 3MF of several build items as one flat part.
HANDLERS = {"3mf": Handler("mesh", read=read, write=write_file, read_scene=read_scene)}
