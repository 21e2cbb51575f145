"""3MF (3D Manufacturing Format, core specification): a zip with one mesh object, millimetres.

The package holds ``[Content_Types].xml``, ``_rels/.rels`` and
``3D/3dmodel.model``. Zip entries carry a fixed date (1980-01-01, or the
export timestamp), so one model always gives the same bytes.

Import follows the root relationship to the model part, reads every mesh
object, resolves components and build items with their affine transforms
and converts the model unit to millimetres. The archive's uncompressed size
is checked against ``MAX_UNZIPPED_BYTES`` before anything is inflated, and
the XML is parsed without entity expansion or network access.
"""

from __future__ import annotations

import io
import zipfile
from datetime import datetime
from typing import Any
from xml.sax.saxutils import escape, quoteattr

import numpy as np
from lxml import etree
from numpy.typing import NDArray

from service.occ.meshing import MeshData
from service.occ.tolerances import MAX_UNZIPPED_BYTES

from .errors import ExchangeError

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


def write(mesh: MeshData, name: str, timestamp: str | None = None) -> bytes:
    """3MF bytes of ``mesh`` (one object, one build item)."""
    vertices = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in mesh.vertices.tolist())
    triangles = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in mesh.triangles.tolist())
    model = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<model unit="millimeter" xml:lang="en-US" xmlns="{CORE}">'
        f'<metadata name="Title">{escape(name)}</metadata>'
        '<metadata name="Application">Knotwork</metadata>'
        f'<resources><object id="1" type="model" name={quoteattr(name)}><mesh>'
        f"<vertices>{vertices}</vertices><triangles>{triangles}</triangles>"
        '</mesh></object></resources><build><item objectid="1"/></build></model>\n'
    )
    when = (1980, 1, 1, 0, 0, 0)
    if timestamp is not None:
        moment = datetime.fromisoformat(timestamp)
        when = (max(moment.year, 1980), moment.month, moment.day, moment.hour, moment.minute, moment.second)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for path, text in (("[Content_Types].xml", _CONTENT_TYPES), ("_rels/.rels", _RELS),
                           ("3D/3dmodel.model", model)):
            info = zipfile.ZipInfo(path, date_time=when)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, text.encode("utf-8"))
    return buffer.getvalue()


def _parser() -> etree.XMLParser:
    return etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False, load_dtd=False)


def read(data: bytes) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (mm) and triangles of every build item of 3MF ``data``."""
    if len(data) == 0:
        raise ExchangeError("the file is empty", "file")
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise ExchangeError(f"not a 3MF file: not a zip archive ({exc})", "file") from None
    with archive:
        infos = archive.infolist()
        if sum(i.file_size for i in infos) > MAX_UNZIPPED_BYTES:
            raise ExchangeError(f"the 3MF archive inflates to more than {MAX_UNZIPPED_BYTES} bytes", "file")
        names = {i.filename for i in infos}
        target = "3D/3dmodel.model"
        try:
            if "_rels/.rels" in names:
                rels = etree.fromstring(archive.read("_rels/.rels"), _parser())
                for rel in rels:
                    if str(rel.get("Type", "")).endswith("/3dmodel"):
                        target = str(rel.get("Target", target)).lstrip("/")
            if target not in names:
                raise ExchangeError("not a 3MF file: no 3D model part in the package", "file")
            root = etree.fromstring(archive.read(target), _parser())
        except (zipfile.BadZipFile, etree.XMLSyntaxError, KeyError, OSError, EOFError) as exc:
            raise ExchangeError(f"the 3MF file is malformed ({type(exc).__name__}: {exc})", "file") from None
    try:
        return _build(root)
    except ExchangeError:
        raise
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        raise ExchangeError(f"the 3MF model is malformed ({type(exc).__name__}: {exc})", "file") from None


def _transform(text: str | None) -> NDArray[np.float64]:
    matrix = np.eye(4)
    if text:
        values = [float(x) for x in text.split()]
        if len(values) != 12:
            raise ExchangeError("a 3MF transform must have 12 numbers", "file")
        matrix[:3, :4] = np.array(values).reshape(4, 3).T
    return matrix


def _build(root: Any) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    ns = root.nsmap.get(None, CORE)
    q = f"{{{ns}}}"
    scale = _UNITS_MM.get(root.get("unit", "millimeter"))
    if scale is None:
        raise ExchangeError(f"unknown 3MF unit {root.get('unit')!r}", "file")
    objects: dict[str, Any] = {}
    resources = root.find(q + "resources")
    if resources is None:
        raise ExchangeError("the 3MF model has no resources", "file")
    for obj in resources.iter(q + "object"):
        objects[obj.get("id")] = obj
    vertices: list[NDArray[np.float64]] = []
    triangles: list[NDArray[np.int64]] = []
    count = [0]

    def place(object_id: str, matrix: NDArray[np.float64], depth: int) -> None:
        if depth > 32:
            raise ExchangeError("the 3MF components nest too deeply (or cyclically)", "file")
        obj = objects.get(object_id)
        if obj is None:
            raise ExchangeError(f"the 3MF build refers to a missing object {object_id!r}", "file")
        mesh = obj.find(q + "mesh")
        if mesh is not None:
            node = mesh.find(q + "vertices")
            points = np.array([[float(v.get("x")), float(v.get("y")), float(v.get("z"))]
                               for v in node.iter(q + "vertex")], dtype=np.float64).reshape(-1, 3)
            tris = np.array([[int(t.get("v1")), int(t.get("v2")), int(t.get("v3"))]
                             for t in mesh.find(q + "triangles").iter(q + "triangle")], dtype=np.int64).reshape(-1, 3)
            if tris.size and (tris.min() < 0 or tris.max() >= points.shape[0]):
                raise ExchangeError("a 3MF triangle refers to a missing vertex", "file")
            placed = points @ matrix[:3, :3].T + matrix[:3, 3]
            if np.linalg.det(matrix[:3, :3]) < 0:
                tris = tris[:, [0, 2, 1]]
            vertices.append(placed)
            triangles.append(tris + count[0])
            count[0] += points.shape[0]
        components = obj.find(q + "components")
        if components is not None:
            for component in components.iter(q + "component"):
                place(component.get("objectid"), matrix @ _transform(component.get("transform")), depth + 1)

    build = root.find(q + "build")
    if build is None:
        raise ExchangeError("the 3MF model has no build section", "file")
    for item in build.iter(q + "item"):
        place(item.get("objectid"), _transform(item.get("transform")), 0)
    if not triangles or sum(t.shape[0] for t in triangles) == 0:
        raise ExchangeError("the 3MF file holds no triangles", "file")
    all_vertices = np.concatenate(vertices) * scale
    if not np.all(np.isfinite(all_vertices)):
        raise ExchangeError("the 3MF file has non-finite coordinates", "file")
    return all_vertices, np.concatenate(triangles)
