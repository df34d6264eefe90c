"""Two input-only corrections of a noisy kinematic input, as a diagnosis of the noisy example's walk-in.

`repho demo` tracks the `medium` noisy example, and on its walk-in the simulated body falls
(docs/tracking.md, "The noisy example's walk-in"). Taking the noise apart showed two causes: the
per-frame jitter and an error in the root orientation (the whole body tilted by a few degrees).
This writes a corrected copy of an input with either or both of:

- ``--low-pass SIGMA``: a Gaussian low-pass over time (SIGMA frames) of the root position and of
  every joint's axis-angle vector. Smoothing axis-angle vectors is what was measured; it is only
  right where they change little from frame to frame (an angle near pi flips the axis), so a
  version in the package would smooth quaternions;
- ``--level SIGMA``: the tilt taken out of every frame from the input's own feet: per frame the
  sole normal of the lower foot box (its box axis that is vertical in the model's rest pose), the
  roll / pitch rotation that makes it vertical, Gaussian-smoothed over time (SIGMA frames), applied
  to the whole body about that foot (the root orientation and position; the object is left alone).

Nothing of the clean clip is used. The low-pass runs first, the levelling on its result.

    repho example --out ex.npz
    python - <<'EOF'   # the demo's noisy input
    from repho.data.loaders.registry import load_sequence; from repho.data.sequence import save
    from repho.eval.noise import add_noise
    save(add_noise(load_sequence("ex.npz").sequence, "medium", 0), "noisy.npz")
    EOF
    python bench/noisy_input_prep.py noisy.npz fixed.npz --low-pass 2 --level 5
    repho track fixed.npz --out run --max-frames 45 --no-video
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter1d

from repho.assets.config import SceneConfig
from repho.assets.scene import build_scene
from repho.data.loaders.registry import load_sequence
from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho.data.sequence import HOISequence, save
from repho.sim.state import STATE_SPEC, StateLayout, reference_states

FOOT_GEOMS = ("L_Ankle_geom", "R_Ankle_geom")
"""The foot boxes of the humanoid (one per ankle body)."""


def low_pass(seq: HOISequence, sigma: float) -> HOISequence:
    """Root positions and joint axis-angle vectors low-passed over time (Gaussian, ``sigma`` frames)."""
    return seq.replace(joint_rot=gaussian_filter1d(seq.joint_rot, sigma, axis=0, mode="nearest"),
                       root_pos=gaussian_filter1d(seq.root_pos, sigma, axis=0, mode="nearest"))


def level(seq: HOISequence, sigma: float) -> tuple[HOISequence, np.ndarray]:
    """``seq`` with the lower foot's tilt taken out of every frame (smoothed over ``sigma`` frames),
    and the (T,) tilt removed, in degrees."""
    scene = build_scene(seq, SceneConfig())
    model, layout = scene.model, StateLayout.from_scene(scene)
    data = mujoco.MjData(model)
    feet = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in FOOT_GEOMS]
    mujoco.mj_resetData(model, data)
    mujoco.mj_kinematics(model, data)
    up_axis = [int(np.argmax(np.abs(data.geom_xmat[g].reshape(3, 3)[2]))) for g in feet]
    up_sign = [float(np.sign(data.geom_xmat[g].reshape(3, 3)[2, a])) for g, a in zip(feet, up_axis)]
    states = reference_states(seq, layout).states
    tilt, pivot = np.zeros((seq.num_frames, 3)), np.zeros((seq.num_frames, 3))
    for t in range(seq.num_frames):
        mujoco.mj_setState(model, data, states[t], STATE_SPEC)
        mujoco.mj_kinematics(model, data)
        k = int(np.argmin([data.geom_xpos[g][2] for g in feet]))
        normal = up_sign[k] * data.geom_xmat[feet[k]].reshape(3, 3)[:, up_axis[k]]
        cross = np.cross(normal, [0.0, 0.0, 1.0])
        size = np.linalg.norm(cross)
        tilt[t] = cross / size * np.arctan2(size, normal[2]) if size > 1e-9 else 0.0
        pivot[t] = data.geom_xpos[feet[k]]
    tilt = gaussian_filter1d(tilt, sigma, axis=0, mode="nearest")
    pivot = gaussian_filter1d(pivot, sigma, axis=0, mode="nearest")
    rot = axis_angle_to_matrix(tilt)
    joint_rot = seq.joint_rot.copy()
    joint_rot[:, 0] = matrix_to_axis_angle(rot @ axis_angle_to_matrix(seq.joint_rot[:, 0]))
    root_pos = pivot + np.einsum("tij,tj->ti", rot, seq.root_pos - pivot)
    return seq.replace(joint_rot=joint_rot, root_pos=root_pos), np.degrees(np.linalg.norm(tilt, axis=1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("input")
    parser.add_argument("out")
    parser.add_argument("--low-pass", type=float, default=0.0, help="Gaussian sigma in frames (0: off).")
    parser.add_argument("--level", type=float, default=0.0, help="Smoothing sigma of the tilt in frames (0: off).")
    args = parser.parse_args()
    seq = load_sequence(args.input).sequence
    if args.low_pass > 0:
        seq = low_pass(seq, args.low_pass)
    if args.level > 0:
        seq, tilt = level(seq, args.level)
        print(f"tilt taken out: mean {tilt.mean():.1f} deg, max {tilt.max():.1f} deg")
    save(seq, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
