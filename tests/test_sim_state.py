"""Reference frames <-> simulator states: poses, finite-difference velocities, round trips."""

from __future__ import annotations

import mujoco
import numpy as np

from repho.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho.sim.hinges import hinge_matrix, nearest_hinge_angles
from repho.sim.state import (
    STATE_SPEC,
    StateLayout,
    angular_velocity_local,
    fit_window,
    linear_velocity,
    pose_from_qpos,
    reference_qpos,
    reference_states,
    sequence_from_states,
    smoothed_rate,
)
from sim_fixtures import example_scene, example_sequence


def _layout() -> StateLayout:
    return StateLayout.from_scene(example_scene())


def test_layout_matches_mj_get_state():
    scene = example_scene()
    lay = _layout()
    data = mujoco.MjData(scene.model)
    rng = np.random.default_rng(0)
    data.qpos[:] = rng.normal(size=scene.model.nq)
    data.qvel[:] = rng.normal(size=scene.model.nv)
    data.qacc_warmstart[:] = rng.normal(size=scene.model.nv)
    data.time = 1.25
    state = np.empty(lay.state_dim)
    mujoco.mj_getState(scene.model, data, state, STATE_SPEC)
    assert state[lay.time] == 1.25
    np.testing.assert_array_equal(state[lay.qpos], data.qpos)
    np.testing.assert_array_equal(state[lay.qvel], data.qvel)
    np.testing.assert_array_equal(state[lay.warmstart], data.qacc_warmstart)


def test_reference_pose_reproduces_forward_kinematics():
    scene, seq, lay = example_scene(), example_sequence(), _layout()
    ref = reference_states(seq, lay)
    fk = seq.joint_positions()
    data = mujoco.MjData(scene.model)
    for t in (0, seq.num_frames // 2, seq.num_frames - 1):
        data.qpos[:] = ref.qpos[t]
        mujoco.mj_kinematics(scene.model, data)
        np.testing.assert_allclose(data.xpos[scene.joint_body], fk[t], atol=1e-9)
        np.testing.assert_allclose(data.xpos[scene.object_body], seq.object_pos[t], atol=1e-12)
        np.testing.assert_allclose(data.xmat[scene.object_body].reshape(3, 3), seq.object_rot[t], atol=1e-9)


def test_qpos_pose_round_trip():
    lay, seq = _layout(), example_sequence()
    rng = np.random.default_rng(1)
    hinges = rng.uniform(-1.4, 1.4, size=(5, 51, 3))
    sub = seq.slice(0, 5)
    qpos = reference_qpos(sub, lay, hinges)
    pose = pose_from_qpos(lay, qpos)
    np.testing.assert_allclose(pose.root_pos, sub.root_pos)
    np.testing.assert_allclose(axis_angle_to_matrix(pose.joint_rot[:, 0]), axis_angle_to_matrix(sub.joint_rot[:, 0]), atol=1e-12)
    np.testing.assert_allclose(pose.object_rot, sub.object_rot, atol=1e-12)
    np.testing.assert_allclose(axis_angle_to_matrix(pose.joint_rot[:, 1:]), hinge_matrix(hinges), atol=1e-12)
    again = nearest_hinge_angles(axis_angle_to_matrix(pose.joint_rot[:, 1:]), hinges + 0.01)
    np.testing.assert_allclose(reference_qpos(sub.replace(joint_rot=pose.joint_rot), lay, again), qpos, atol=1e-12)


def test_sequence_from_states_round_trip():
    lay, seq = _layout(), example_sequence()
    ref = reference_states(seq, lay)
    out = sequence_from_states(lay, ref.states, seq)
    np.testing.assert_allclose(out.root_pos, seq.root_pos, atol=1e-12)
    np.testing.assert_allclose(axis_angle_to_matrix(out.joint_rot), axis_angle_to_matrix(seq.joint_rot), atol=1e-9)
    np.testing.assert_allclose(out.object_pos, seq.object_pos, atol=1e-12)
    np.testing.assert_allclose(out.object_rot, seq.object_rot, atol=1e-9)
    assert out.fps == seq.fps and out.object_name == seq.object_name


def test_finite_differences_hand_computed():
    dt = 0.5
    x = np.array([[0.0], [1.0], [4.0], [9.0]])
    # ends: (1 - 0) / 0.5, (9 - 4) / 0.5; inside: (4 - 0) / 1, (9 - 1) / 1
    np.testing.assert_allclose(linear_velocity(x, dt)[:, 0], [2.0, 4.0, 8.0, 10.0])
    # constant body-frame rate w about z: R_t = Rz(w t)
    w = 0.8
    rot = axis_angle_to_matrix(np.array([[0, 0, w * k * dt] for k in range(4)]))
    np.testing.assert_allclose(angular_velocity_local(rot, dt), np.tile([0, 0, w], (4, 1)), atol=1e-12)


def test_reference_velocities_of_a_constant_twist():
    """Root and object moving at constant linear velocity and constant body-frame angular velocity."""
    lay, seq = _layout(), example_sequence()
    t = np.arange(6) / seq.fps
    v, w_body = np.array([0.3, -0.2, 0.1]), np.array([0.2, -0.5, 0.9])
    r0 = axis_angle_to_matrix(np.array([0.1, 0.2, 0.3]))
    rot = r0 @ axis_angle_to_matrix(t[:, None] * w_body)  # R(t) = R0 exp(t [w])
    joint_rot = seq.joint_rot[:6].copy()
    joint_rot[:, 0] = matrix_to_axis_angle(rot)
    joint_rot[:, 1:] = 0.1 * t[:, None, None]  # all joints turn about (1,1,1) at a constant rate
    sub = seq.slice(0, 6).replace(
        root_pos=seq.root_pos[0] + t[:, None] * v, joint_rot=joint_rot,
        object_pos=seq.object_pos[0] + t[:, None] * v, object_rot=rot,
    )
    ref = reference_states(sub, lay)
    np.testing.assert_allclose(ref.qvel[:, lay.root_dof : lay.root_dof + 3], np.tile(v, (6, 1)), atol=1e-12)
    np.testing.assert_allclose(ref.qvel[:, lay.root_dof + 3 : lay.root_dof + 6], np.tile(w_body, (6, 1)), atol=1e-9)
    np.testing.assert_allclose(ref.qvel[:, lay.object_dof + 3 : lay.object_dof + 6], np.tile(w_body, (6, 1)), atol=1e-9)
    np.testing.assert_allclose(ref.qvel[:, lay.hinge_dof], np.gradient(ref.hinges, 1 / seq.fps, axis=0), atol=1e-12)
    # MuJoCo's own body velocity from this qvel is the reference's: check the object.
    scene = example_scene()
    data = mujoco.MjData(scene.model)
    data.qpos[:], data.qvel[:] = ref.qpos[2], ref.qvel[2]
    mujoco.mj_forward(scene.model, data)
    vel = np.empty(6)
    mujoco.mj_objectVelocity(scene.model, data, mujoco.mjtObj.mjOBJ_XBODY, scene.object_body, vel, 0)
    np.testing.assert_allclose(vel[3:], v, atol=1e-9)
    np.testing.assert_allclose(vel[:3], rot[2] @ w_body, atol=1e-9)


def test_fit_window_is_odd_and_fits_the_clip():
    assert fit_window(9, 100) == 9
    assert fit_window(8, 100) == 7
    assert fit_window(9, 6) == 5
    assert fit_window(9, 2) == 1 and fit_window(1, 100) == 1


def test_fitted_rates_are_exact_on_a_quadratic_and_central_differences_for_a_window_of_one():
    dt = 1 / 30
    t = np.arange(20) * dt
    x = np.stack([1.0 + 2.0 * t - 3.0 * t ** 2, 0.5 * t], axis=1)
    np.testing.assert_allclose(smoothed_rate(x, dt, 9), np.stack([2.0 - 6.0 * t, 0.5 + 0 * t], axis=1), atol=1e-9)
    np.testing.assert_array_equal(smoothed_rate(x, dt, 1), linear_velocity(x, dt))


def test_fitted_rates_keep_per_frame_jitter_out_of_the_velocity():
    """1 cm of per-frame jitter (the medium noise model's pelvis) on a body moving at 0.5 m/s:
    central differences are off by ~0.2 m/s (the one-sided first frame, a start state's, by ~0.4),
    the 9-frame fit by a fifth of that."""
    dt, rng = 1 / 30, np.random.default_rng(0)
    t = np.arange(300) * dt
    x = (0.5 * t + rng.normal(0.0, 0.01, t.shape))[:, None]
    central = np.sqrt(((linear_velocity(x, dt) - 0.5) ** 2).mean())
    fitted = np.sqrt(((smoothed_rate(x, dt, 9) - 0.5) ** 2).mean())
    assert central > 0.15 and fitted < 0.3 * central


def test_reference_states_with_a_velocity_window_fit_the_hinge_rates():
    lay, seq = _layout(), example_sequence()
    sub = seq.slice(0, 30)
    plain, fitted = reference_states(sub, lay), reference_states(sub, lay, velocity_window=9)
    np.testing.assert_array_equal(plain.qpos, fitted.qpos)
    np.testing.assert_allclose(fitted.qvel[:, lay.hinge_dof], smoothed_rate(plain.hinges, 1 / seq.fps, 9), atol=1e-12)
    assert not np.allclose(plain.qvel, fitted.qvel)
