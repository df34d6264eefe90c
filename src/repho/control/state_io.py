"""A :class:`repho.control.search.SearchState` as one ``.npz`` of plain arrays (no pickle), so a
search saved at a window boundary continues to the same result after Ctrl-C or kill -9.

:func:`search_state_arrays` / :func:`search_state_from_arrays` are the array form alone, for files
that hold several searches (the sampling recovery's checkpoint keeps its rollout cache so).
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from repho.control.search import Boundary, Node, SearchState
from repho.errors import input_error
from repho.utils.atomic import atomic_path

SCHEMA = "repho.search_state/1"
"""Schema string stored in the file."""

_NODE_STEP_FIELDS = ("targets", "states", "hand_contact", "step_cost")


def search_state_arrays(state: SearchState) -> dict[str, np.ndarray]:
    """``state`` as named plain arrays (its scalars as JSON text in ``meta``)."""
    nodes = state.nodes
    steps = np.array([n.targets.shape[0] for n in nodes], dtype=np.int64)
    s_dim = state.start_state.shape[0]
    meta = {
        "schema": SCHEMA, "direction": state.direction, "start_frame": state.start_frame,
        "end_frame": state.end_frame, "seed": state.seed, "backtracks": state.backtracks, "stopped": state.stopped,
        "control_steps": state.control_steps, "physics_steps": state.physics_steps, "seconds": state.seconds,
        "windows": state.windows, "failed_by": list(state.failed_by),
        "stall_frame": state.stall_frame, "stall_deaths": state.stall_deaths,
    }
    return {
        "meta": np.array(json.dumps(meta)),
        "node_parent": np.array([n.parent for n in nodes], dtype=np.int64),
        "node_frame": np.array([n.frame for n in nodes], dtype=np.int64),
        "node_steps": steps,
        "node_horizon": np.array([n.horizon for n in nodes], dtype=np.int64),
        "node_counters": np.array([n.counters for n in nodes], dtype=np.int64).reshape(-1, 2),
        "node_knots": np.stack([n.knots for n in nodes]) if nodes else np.zeros((0, 1, 153)),
        "targets": np.concatenate([n.targets for n in nodes]) if nodes else np.zeros((0, 153)),
        "states": np.concatenate([n.states for n in nodes]) if nodes else np.zeros((0, s_dim)),
        "hand_contact": np.concatenate([n.hand_contact for n in nodes]) if nodes else np.zeros((0, 2), dtype=bool),
        "step_cost": np.concatenate([n.step_cost for n in nodes]) if nodes else np.zeros(0),
        "stack_frame": np.array([b.frame for b in state.stack], dtype=np.int64),
        "stack_size": np.array([len(b.nodes) for b in state.stack], dtype=np.int64),
        "stack_nodes": np.array([i for b in state.stack for i in b.nodes], dtype=np.int64),
        "visit_frame": np.array(sorted(state.visits), dtype=np.int64),
        "visit_count": np.array([state.visits[f] for f in sorted(state.visits)], dtype=np.int64),
        "start_state": state.start_state,
        "start_plan": np.zeros((0, 153)) if state.start_plan is None else state.start_plan,
        "start_alternatives": np.zeros((0, s_dim)) if state.start_alternatives is None else state.start_alternatives,
    }


def save_search_state(state: SearchState, path: Path) -> Path:
    """Write ``state`` atomically to ``path``."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **search_state_arrays(state))
    return Path(path)


def load_search_state(path: Path) -> SearchState:
    """Read a file written by :func:`save_search_state`; a bad file raises RephoError naming it."""
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise input_error(path, None, f"unreadable search state ({exc})") from None
    return search_state_from_arrays(data, path)


def search_state_from_arrays(data: Mapping[str, np.ndarray], where: str | Path) -> SearchState:
    """Inverse of :func:`search_state_arrays`; a missing or malformed entry raises RephoError
    naming ``where`` (the file)."""
    try:
        meta = json.loads(str(data["meta"]))
    except (KeyError, ValueError) as exc:
        raise input_error(where, "meta", f"unreadable search state ({exc})") from None
    if meta.get("schema") != SCHEMA:
        raise input_error(where, "schema", f"expected {SCHEMA!r}, got {meta.get('schema')!r}")
    for key in ("failed_by", "stall_frame", "stall_deaths"):
        if key not in meta:
            raise input_error(where, key, "missing (a search state of an older repho: start the run again)")
    try:
        return _search_state(data, meta)
    except (KeyError, IndexError, ValueError) as exc:
        raise input_error(where, None, f"unreadable search state ({exc!r})") from None


def _search_state(data: Mapping[str, np.ndarray], meta: dict) -> SearchState:
    cuts = np.concatenate([[0], np.cumsum(data["node_steps"])])
    nodes = []
    for i in range(len(data["node_parent"])):
        a, b = int(cuts[i]), int(cuts[i + 1])
        step = {name: data[name][a:b].copy() for name in _NODE_STEP_FIELDS}
        nodes.append(Node(parent=int(data["node_parent"][i]), frame=int(data["node_frame"][i]),
                          counters=data["node_counters"][i].copy(), knots=data["node_knots"][i].copy(),
                          horizon=int(data["node_horizon"][i]), **step))
    bounds = np.concatenate([[0], np.cumsum(data["stack_size"])])
    stack = [Boundary(int(f), [int(x) for x in data["stack_nodes"][bounds[i]:bounds[i + 1]]])
             for i, f in enumerate(data["stack_frame"])]
    return SearchState(
        direction=int(meta["direction"]), start_frame=int(meta["start_frame"]), end_frame=int(meta["end_frame"]),
        start_state=data["start_state"].copy(), seed=int(meta["seed"]), nodes=nodes, stack=stack,
        visits={int(f): int(c) for f, c in zip(data["visit_frame"], data["visit_count"])},
        backtracks=int(meta["backtracks"]), stopped=str(meta["stopped"]), control_steps=int(meta["control_steps"]),
        physics_steps=int(meta["physics_steps"]), seconds=float(meta["seconds"]), windows=int(meta["windows"]),
        failed_by=tuple(str(r) for r in meta["failed_by"]),
        stall_frame=int(meta["stall_frame"]), stall_deaths={str(k): int(v) for k, v in meta["stall_deaths"].items()},
        start_plan=_start_plan(data), start_alternatives=_start_alternatives(data),
    )


def _start_plan(data: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """The saved start plan; None when it is empty or the file predates start plans (written
    before the key existed: those searches all started from the zero plan)."""
    if "start_plan" not in data or data["start_plan"].shape[0] == 0:
        return None
    return data["start_plan"].copy()


def _start_alternatives(data: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """The saved start alternatives; None when there are none or the file predates them (those
    searches all started from their start state alone)."""
    if "start_alternatives" not in data or data["start_alternatives"].shape[0] == 0:
        return None
    return data["start_alternatives"].copy()
