"""Where the sensors the simulator reads sit in ``sensordata`` (the scene adds them, see assets).

The backend reads human body kinematics from per-body frame sensors (``<body>_pos``, ``_quat``,
``_linvel``, ``_angvel``, objtype ``xbody`` = the body frame, i.e. the joint), hand forces from the
two hand ``contact`` sensors (``reduce="netforce"``, 3 values) and the largest contact force on the
humanoid from one ``contact`` sensor (``reduce="maxforce"``, 3 values). The object's pose and
velocity come from its free joint, so it needs no sensor.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from repho.assets.humanoid import FRAME_SENSOR_KINDS, HAND_SENSORS, MAX_CONTACT_SENSOR
from repho.data.skeleton import JOINT_NAMES
from repho.errors import RephoError


def _address(model: mujoco.MjModel, name: str, dim: int) -> np.ndarray:
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
    if sid < 0:
        raise RephoError(
            f"scene: sensor {name!r}: missing (build the scene with SceneConfig body_frame_sensors=True and "
            "max_contact_sensor=True)"
        )
    if int(model.sensor_dim[sid]) != dim:
        raise RephoError(f"scene: sensor {name!r}: has {int(model.sensor_dim[sid])} values, expected {dim}")
    adr = int(model.sensor_adr[sid])
    return np.arange(adr, adr + dim)


@dataclass(frozen=True)
class SensorLayout:
    """Index arrays into ``sensordata`` (gather with ``sensordata[:, idx]``)."""

    body_pos: np.ndarray
    """(52, 3) framepos of each SMPL-H body."""
    body_quat: np.ndarray
    """(52, 4) framequat (wxyz)."""
    body_linvel: np.ndarray
    """(52, 3) framelinvel (world)."""
    body_angvel: np.ndarray
    """(52, 3) frameangvel (world)."""
    hand_force: np.ndarray
    """(2, 3) net contact force on the left / right hand."""
    max_contact: np.ndarray
    """(3,) the largest single contact force on the humanoid (normal, two tangential)."""

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> SensorLayout:
        """Look the sensors up by the names the scene gives them; RephoError if one is missing."""
        dims = {"pos": 3, "quat": 4, "linvel": 3, "angvel": 3}
        frame = {
            suffix: np.stack([_address(model, f"{name}_{suffix}", dims[suffix]) for name in JOINT_NAMES])
            for suffix, _ in FRAME_SENSOR_KINDS
        }
        return cls(
            body_pos=frame["pos"],
            body_quat=frame["quat"],
            body_linvel=frame["linvel"],
            body_angvel=frame["angvel"],
            hand_force=np.stack([_address(model, name, 3) for name in HAND_SENSORS]),
            max_contact=_address(model, MAX_CONTACT_SENSOR, 3),
        )
