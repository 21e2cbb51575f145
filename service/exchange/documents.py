"""Documents to and from OpenCascade's XCAF assemblies: :class:`service.model.Model` <-> :class:`XDocument`.

:mod:`service.occ.xcaf` reads STEP and IGES assemblies into an
:class:`~service.occ.xcaf.XDocument` (nodes and parts by index, each part a
``TopoDS_Shape``) and writes one back. This module maps that neutral form to
the service's document and back:

- Reading (:func:`model_from_xdocument`): node ``i`` becomes ``"n{i}"``, part
  ``k`` becomes ``"p{k}"`` holding its shape as BREP text (millimetres), with
  its name, colour, face colours (``TopExp`` order, as the part's B-rep faces
  are numbered everywhere) and layers; a node keeps its name, local
  transform, colour, layer and, for an assembly, its product name. A name the
  file does not give is taken from what it refers to: a nameless instance is
  named after its part (OpenCascade's own rule), a nameless part after its
  first instance, a nameless assembly after its product, and the document
  after its root.
- Writing (:func:`xdocument_from_model`): each part's shape is built once
  (:func:`service.occ.bridge.shape_from_part`: the BREP text, kernel faces
  sewn, a mesh as facets), kernel face colours reordered from kernel-face
  order to the sewn shape's ``TopExp`` order.

Everything here runs where OpenCascade may run: in a worker, and on imported
data in the sandbox.
"""

from __future__ import annotations

from collections.abc import Mapping

from OCP.TopoDS import TopoDS_Shape

from service.model import UNITS, Color, Model, Node, Part
from service.occ.bridge import BuiltShape, brep_to_bytes, iter_faces
from service.occ.xcaf import XDocument, XNode, XPart


def model_from_xdocument(document: XDocument, fallback: str = "model") -> Model:
    """The service's document of an XCAF read (see the module docstring), named like its root.

    Parameters
    ----------
    document : XDocument
        What :func:`service.occ.xcaf.read_xcaf` gave.
    fallback : str
        The name of what has no name and nothing to take one from.
    """
    first_instance: dict[int, str] = {}
    for node in document.nodes:
        if node.part is not None and node.name and node.part not in first_instance:
            first_instance[node.part] = node.name
    root = document.nodes[document.root]
    fallback = root.name or root.product or (
        document.parts[root.part].name if root.part is not None else None) or fallback
    part_names = [part.name or first_instance.get(k) or fallback for k, part in enumerate(document.parts)]
    parts = tuple(
        Part(f"p{k}", part_names[k], part.color, part.face_colors, brep=brep_to_bytes(part.shape), layers=part.layers)
        for k, part in enumerate(document.parts)
    )
    nodes = []
    for i, node in enumerate(document.nodes):
        if node.part is not None:
            label = node.name or part_names[node.part]
        else:
            label = node.name or node.product or fallback
        nodes.append(Node(f"n{i}", label, node.transform, node.color, node.layer,
                          tuple(f"n{c}" for c in node.children), None if node.part is None else f"p{node.part}",
                          node.product if node.part is None else None))
    unit = document.unit if document.unit in UNITS else None
    return Model(fallback, parts, tuple(nodes), f"n{document.root}", unit)


def topexp_face_colors(built: BuiltShape, colors: tuple[Color | None, ...]) -> tuple[Color | None, ...]:
    """Face colours given per ``built.faces`` entry, reordered to ``built.shape``'s faces in ``TopExp`` order."""
    if not colors:
        return ()
    faces = iter_faces(built.shape)
    ordered: list[Color | None] = [None] * len(faces)
    for face, color in zip(built.faces, colors):
        for k, candidate in enumerate(faces):
            if candidate.IsSame(face):
                ordered[k] = color
                break
    return tuple(ordered) if any(c is not None for c in ordered) else ()


def xdocument_from_model(model: Model, parts: Mapping[str, BuiltShape]) -> XDocument:
    """The XCAF form of ``model``, its parts given built (by part id) and placed by its nodes.

    The root is named like the document (a STEP file's top product), so the document's name survives.
    """
    index = {node.id: i for i, node in enumerate(model.nodes)}
    part_index = {part.id: k for k, part in enumerate(model.parts)}
    xparts = []
    for part in model.parts:
        built = parts[part.id]
        shape: TopoDS_Shape = built.shape
        face_colors = part.face_colors if part.brep is not None else topexp_face_colors(built, part.face_colors)
        xparts.append(XPart(part.name, shape, part.color, face_colors, part.layers))
    xnodes = []
    for node in model.nodes:
        name = model.name if node.id == model.root else node.name
        xnodes.append(XNode(name, node.transform, node.color, node.layer, tuple(index[c] for c in node.children),
                            None if node.part is None else part_index[node.part], node.product))
    return XDocument(tuple(xnodes), tuple(xparts), index[model.root], model.unit)
