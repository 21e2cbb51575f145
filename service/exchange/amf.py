"""AMF (Additive Manufacturing File Format) through cadquery's ``AmfWriter``, millimetres.

cadquery's writer takes a tessellation (vertex objects with ``x``, ``y``,
``z`` and index triples); we hand it our mesh, so the AMF holds exactly the
triangles the report describes. cadquery is imported only when an AMF is
written (it is slow to import). Its root element says ``units="mm"``; the
standard's attribute is ``unit="millimeter"``, which the exporter writes
instead.
"""

from __future__ import annotations

import io
from typing import TYPE_CHECKING, NamedTuple

from service.errors import ExchangeError
from service.mesh import MeshData

from .registry import Handler, Written

if TYPE_CHECKING:
    from .formats import ExportOptions
    from .scene import MeshScene


class _Vertex(NamedTuple):
    x: float
    y: float
    z: float


def write(mesh: MeshData) -> bytes:
    """AMF XML of ``mesh``."""
    try:
        from cadquery.occ_impl.exporters.amf import AmfWriter
    except ImportError as exc:  # cadquery is a declared dependency; say so if it is missing
        raise ExchangeError(f"the AMF format is not available (cadquery is not installed: {exc})", "format") from None
    vertices = [_Vertex(*p) for p in mesh.vertices.tolist()]
    triangles = [tuple(t) for t in mesh.triangles.tolist()]
    buffer = io.BytesIO()
    AmfWriter((vertices, triangles)).writeAmf(buffer)
    data = buffer.getvalue()
    # cadquery writes units="mm"; the AMF standard (ISO/ASTM 52915) names the attribute unit="millimeter".
    head, sep, rest = data.partition(b'<amf units="mm"')
    if not sep:
        raise ExchangeError("cadquery's AMF writer produced an unexpected document", "format")
    return head + b'<amf unit="millimeter"' + rest


def write_file(scene: MeshScene, options: ExportOptions) -> Written:
    mesh = scene.flat
    return Written(write(mesh))


HANDLERS = {"amf": Handler("mesh", write=write_file)}
