"""Object templates of the camera-frame datasets: BEHAVE ``objects/`` and InterCap ``objs/`` meshes.

Both datasets (and VisTracker / InterTrack, which reuse them) pose the template *centred on its
vertex mean*; :func:`read_template` does the same when ``centre`` is set.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from repho.data.mesh import load_mesh
from repho.errors import input_error

BEHAVE_TEMPLATES = {
    "backpack": "backpack/backpack_f1000.ply", "basketball": "basketball/basketball_f1000.ply",
    "boxlarge": "boxlarge/boxlarge_f1000.ply", "boxtiny": "boxtiny/boxtiny_f1000.ply",
    "boxlong": "boxlong/boxlong_f1000.ply", "boxsmall": "boxsmall/boxsmall_f1000.ply",
    "boxmedium": "boxmedium/boxmedium_f1000.ply", "chairblack": "chairblack/chairblack_f2500.ply",
    "chairwood": "chairwood/chairwood_f2500.ply", "monitor": "monitor/monitor_closed_f1000.ply",
    "keyboard": "keyboard/keyboard_f1000.ply", "plasticcontainer": "plasticcontainer/plasticcontainer_f1000.ply",
    "stool": "stool/stool_f1000.ply", "tablesquare": "tablesquare/tablesquare_f2000.ply",
    "toolbox": "toolbox/toolbox_f1000.ply", "suitcase": "suitcase/suitcase_f1000.ply",
    "tablesmall": "tablesmall/tablesmall_f1000.ply", "yogamat": "yogamat/yogamat_f1000.ply",
    "yogaball": "yogaball/yogaball_f1000.ply", "trashbin": "trashbin/trashbin_f1000.ply",
}
"""BEHAVE simplified meshes used for registration, relative to ``objects/`` (behave-dataset
``tools/parse_obj_pose.py``)."""

INTERCAP_OBJECTS = {
    "01": "suitcase1", "02": "skate", "03": "sports", "04": "umbrella", "05": "tennis",
    "06": "suitcase2", "07": "chair1", "08": "bottle", "09": "cup", "10": "chair2",
}
"""InterCap object ids (``objZZ`` in sequence names, ``objs/ZZ.ply`` templates) and the names
StackFLOW gives them (``stackflow/datasets/intercap_metadata.py``)."""

SEARCH_LEVELS = 5
"""How many parent folders of the input are searched for ``objects/`` or ``objs/``."""


def object_name_from_sequence(seq_name: str) -> str | None:
    """BEHAVE ``Date03_Sub04_boxtiny_hand`` -> ``boxtiny``; InterCap ``ICapS01_sub01_obj05_Seg_0`` ->
    ``racket``; None when the name has neither form."""
    parts = seq_name.split("_")
    for p in parts:
        if p.lower().startswith("obj") and p[3:] in INTERCAP_OBJECTS:
            return INTERCAP_OBJECTS[p[3:]]
    if len(parts) >= 3 and parts[0].startswith("Date"):
        return parts[2]
    return None


def find_template(name: str, start: Path) -> Path | None:
    """Search ``objects/<BEHAVE file>`` or ``objs/<id>.ply`` in ``start`` and its parents."""
    rel = [Path("objects") / BEHAVE_TEMPLATES[name]] if name in BEHAVE_TEMPLATES else []
    rel += [Path("objects") / name / f"{name}.ply", Path("objects") / name / f"{name}.obj"]
    ids = [k for k, v in INTERCAP_OBJECTS.items() if v == name]
    rel += [Path("objs") / f"{k}.ply" for k in ids]
    folder = start if start.is_dir() else start.parent
    for level, base in enumerate([folder, *folder.parents]):
        if level > SEARCH_LEVELS:
            break
        for r in rel:
            if (base / r).is_file():
                return base / r
    return None


def read_template(path: Path, centre: bool, warnings_out: list[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh (:func:`repho.data.mesh.load_mesh`) -> vertices (V, 3) (centred on their
    mean if ``centre``), faces (F, 3).

    Raises RephoError for missing, unreadable or empty meshes, and for non-manifold ones (an edge
    shared by more than two triangles), which convex decomposition and inside tests cannot use.
    """
    verts, faces = load_mesh(path, warnings_out)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts > 2).any():
        raise input_error(path, None, f"non-manifold mesh: {int((counts > 2).sum())} edges shared by more than "
                                      "two triangles; repair it (e.g. trimesh or MeshLab) or pass another --object-mesh")
    if centre:
        verts = verts - verts.mean(0)
    return verts, faces
