"""What a mesh writer is given: the document, each part's mesh once, and the flat placed mesh.

A structured mesh format (GLB, 3MF, OBJ) writes :attr:`MeshScene.meshes`
once per part and places them by the document's nodes; a flattened one
(STL, PLY, AMF, VRML) writes :attr:`MeshScene.flat`, every instance placed,
which is also the mesh the export's report describes. Pure NumPy over
:mod:`service.model` and :mod:`service.mesh` (no OpenCascade): readers and
tests can build a scene from meshes they hold.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from service.mesh import MeshData, concatenated, placed_mesh
from service.model import Color, Instance, Model, Part, scale_of


@dataclass(frozen=True)
class MeshScene:
    """A document ready for a mesh writer.

    Attributes
    ----------
    model : Model
    meshes : mapping of str to MeshData
        By part id, in the part's own coordinates (millimetres); a part of curves only has none.
    flat : MeshData
        Every instance's mesh placed by its world transform, instance after instance
        (:meth:`service.model.Model.instances`): what flattened formats write.
    """

    model: Model
    meshes: Mapping[str, MeshData]
    flat: MeshData

    def placed(self) -> list[tuple[Instance, MeshData]]:
        """``(instance, its part's mesh)`` of every instance whose part has a mesh, in :meth:`Model.instances` order."""
        return [(i, self.meshes[i.part.id]) for i in self.model.instances() if i.part.id in self.meshes]

    def max_scales(self) -> dict[str, float]:
        """The largest scale each meshed part is placed with (the factor its rounding is magnified by)."""
        scales: dict[str, float] = {}
        for instance, _ in self.placed():
            scales[instance.part.id] = max(scales.get(instance.part.id, 0.0), scale_of(instance.transform))
        return scales


def scene_from_meshes(model: Model, meshes: Mapping[str, MeshData]) -> MeshScene:
    """The scene of ``model`` with these part meshes; :attr:`MeshScene.flat` placed here (no tolerance kept)."""
    flat = concatenated([placed_mesh(meshes[i.part.id], i.transform) for i in model.instances()
                         if i.part.id in meshes])
    return MeshScene(model, meshes, flat)


def triangle_colors(part: Part, mesh: MeshData, color: Color | None) -> list[tuple[Color | None, NDArray[np.int64]]]:
    """The triangles of ``mesh`` grouped by the colour they show (groups in the order of the part's faces).

    A triangle of a face with a face colour (``part.face_colors[mesh.face_index[t]]``) shows that
    colour (a face's colour is more specific than its solid's, as in OpenCascade's ``XCAFPrs``);
    every other triangle shows ``color``, the instance's effective colour.

    Returns
    -------
    list of (colour or None, (k,) int64 triangle indices)
        Every triangle in exactly one group; one group when the part has no face colours.
    """
    count = int(mesh.triangles.shape[0])
    if not part.face_colors or mesh.face_index is None or not any(part.face_colors):
        return [(color, np.arange(count, dtype=np.int64))]
    palette: list[Color | None] = []
    slot: dict[Color | None, int] = {}
    face_slots = np.empty(len(part.face_colors) + 1, dtype=np.int64)
    for face, face_color in enumerate((*part.face_colors, None)):
        shown = face_color if face_color is not None else color
        if shown not in slot:
            slot[shown] = len(palette)
            palette.append(shown)
        face_slots[face] = slot[shown]
    faces = np.asarray(mesh.face_index, dtype=np.int64)
    # A face index past the colour list (should not happen) shows the instance colour.
    faces = np.where((faces >= 0) & (faces < len(part.face_colors)), faces, len(part.face_colors))
    groups = face_slots[faces]
    order = np.argsort(groups, kind="stable")
    bounds = np.searchsorted(groups[order], np.arange(len(palette) + 1))
    found = [(palette[k], order[bounds[k]:bounds[k + 1]]) for k in range(len(palette))]
    return [(shown, triangles) for shown, triangles in found if triangles.size]
