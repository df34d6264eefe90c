"""Skeleton offsets of a humanoid MJCF (PHC / InterMimic / PhysHOI lineage), by body name.

Those humanoids have one body per SMPL-H joint, named as :data:`repho.data.skeleton.JOINT_NAMES`
(``Pelvis``, ``L_Hip``, ..., ``R_Thumb3``), nested as the SMPL-H tree, each body's ``pos`` being its
rest offset from the parent body, with no body ``quat``/``euler`` (so the rest frames are aligned
with the file's axes, repho's rest convention, :mod:`repho.data.kinematics`). Files written for
these humanoids (InterAct ``.pt``, PhysHOI ``.pt``) store joints in the MJCF body (nesting) order;
:attr:`MjcfSkeleton.smplh_from_mjcf` maps them to SMPL-H order.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repho.data.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS, index_by_name
from repho.errors import input_error

_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True, eq=False)
class MjcfSkeleton:
    """The SMPL-H skeleton read from a humanoid MJCF."""

    body_names: tuple[str, ...]
    """(52,) body names in MJCF nesting (depth-first) order, the order of the data files' columns."""
    offsets: np.ndarray
    """(52, 3) rest offset of each joint from its parent, SMPL-H order, metres (row 0 = 0)."""
    smplh_from_mjcf: np.ndarray
    """(52,) int: for each SMPL-H joint, its index in :attr:`body_names`."""
    root_pos: np.ndarray
    """(3,) ``pos`` of the root body in the file (its spawn position; not an offset)."""
    path: Path
    """The file read."""

    def to_smplh(self, per_body: np.ndarray) -> np.ndarray:
        """(..., 52, k) values in MJCF body order -> (..., 52, k) in SMPL-H order."""
        return per_body[..., self.smplh_from_mjcf, :]


def _vec(path: Path, body: ET.Element, attr: str, default: np.ndarray) -> np.ndarray:
    text = body.get(attr)
    if text is None:
        return default
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        raise input_error(path, f"body {body.get('name')}: {attr}", f"not numbers: {text!r}") from None
    if values.shape != default.shape or not np.all(np.isfinite(values)):
        raise input_error(path, f"body {body.get('name')}: {attr}", f"expected {default.size} finite numbers, got {text!r}")
    return values


def load_mjcf_skeleton(path: str | Path) -> MjcfSkeleton:
    """Parse the body tree of a humanoid MJCF; raise RephoError unless it is an SMPL-H humanoid."""
    path = Path(path)
    if not path.is_file():
        raise input_error(path, None, "humanoid MJCF not found")
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise input_error(path, None, f"not a readable MJCF/XML file ({exc})") from None
    world = root.find("worldbody")
    if world is None:
        raise input_error(path, "worldbody", "missing")
    compiler = root.find("compiler")
    if compiler is not None and compiler.get("coordinate", "local") != "local":
        raise input_error(path, "compiler: coordinate", "only local body coordinates are supported")
    tops = [b for b in world.findall("body")]
    names: list[str] = []
    pos: list[np.ndarray] = []
    parent_name: dict[str, str | None] = {}

    def visit(body: ET.Element, parent: str | None) -> None:
        name = body.get("name")
        if not name:
            raise input_error(path, "body", "a body without a name")
        quat = _vec(path, body, "quat", _IDENTITY_QUAT)
        if body.get("euler") is not None or body.get("axisangle") is not None or not np.allclose(
            np.abs(quat), _IDENTITY_QUAT, atol=1e-6
        ):
            raise input_error(path, f"body {name}", "rotated body frames are not supported (rest frames must align with the world)")
        names.append(name)
        pos.append(_vec(path, body, "pos", np.zeros(3)))
        parent_name[name] = parent
        for child in body.findall("body"):
            visit(child, name)

    humanoids = [b for b in tops if b.get("name") == JOINT_NAMES[0]]
    if len(humanoids) != 1:
        raise input_error(path, "worldbody", f"expected one top-level body named {JOINT_NAMES[0]!r}")
    visit(humanoids[0], None)
    if len(names) != NUM_JOINTS or len(set(names)) != NUM_JOINTS:
        raise input_error(path, "body", f"humanoid has {len(names)} bodies, expected {NUM_JOINTS} SMPL-H bodies")
    try:
        order = index_by_name(names)
    except KeyError as exc:
        raise input_error(path, "body", str(exc.args[0])) from None
    for j, p in enumerate(PARENTS):
        got = parent_name[JOINT_NAMES[j]]
        want = None if p < 0 else JOINT_NAMES[p]
        if got != want:
            raise input_error(path, f"body {JOINT_NAMES[j]}", f"parent is {got}, SMPL-H needs {want}")
    pos_arr = np.array(pos)
    offsets = pos_arr[order].copy()
    offsets[0] = 0.0
    return MjcfSkeleton(
        body_names=tuple(names), offsets=offsets, smplh_from_mjcf=order, root_pos=pos_arr[0].copy(), path=path
    )
