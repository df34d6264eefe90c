"""MujocoCPUBackend: shapes, set/get exactness, bit-exact restarts, NaN isolation, current frames."""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from repho.sim.backend import SimBackend, SimFrame
from repho.sim.config import SimConfig
from repho.sim.mujoco_cpu import MujocoCPUBackend
from repho.sim.state import STATE_SPEC, StateLayout, reference_states
from sim_fixtures import example_scene, example_sequence

FRAMES = np.array([0, 40, 80, 120])


def _setup(num_envs: int = 4):
    scene, seq = example_scene(), example_sequence()
    ref = reference_states(seq, StateLayout.from_scene(scene))
    backend = MujocoCPUBackend(scene, num_envs, SimConfig(num_threads=2))
    frames = FRAMES[np.arange(num_envs) % len(FRAMES)]
    backend.set_state(np.arange(num_envs), ref.states[frames])
    return backend, ref, frames


def _targets(ref, frames, k):
    return torch.from_numpy(ref.hinges[np.minimum(frames + k, len(ref.hinges) - 1)].reshape(len(frames), -1))


def test_protocol_and_frame_shapes():
    backend, ref, frames = _setup()
    assert isinstance(backend, SimBackend)
    backend.step(_targets(ref, frames, 1))
    f = backend.frame()
    assert isinstance(f, SimFrame)
    e = backend.num_envs
    shapes = {
        "body_pos": (e, 52, 3), "body_quat": (e, 52, 4), "body_linvel": (e, 52, 3), "body_angvel": (e, 52, 3),
        "object_pos": (e, 3), "object_quat": (e, 4), "object_linvel": (e, 3), "object_angvel": (e, 3),
        "hinge_pos": (e, 51, 3), "hinge_vel": (e, 51, 3), "hand_force": (e, 2), "max_contact_force": (e,),
        "finite": (e,),
    }
    for name, shape in shapes.items():
        value = getattr(f, name)
        assert tuple(value.shape) == shape, name
        assert value.dtype == (torch.bool if name == "finite" else torch.float32), name
    assert bool(f.finite.all())
    assert backend.get_state().shape == (e, backend.state_dim)


def test_set_get_state_is_exact_and_frame_follows():
    backend, ref, frames = _setup()
    np.testing.assert_array_equal(backend.get_state(), ref.states[frames])
    f = backend.frame()
    fk = example_sequence().joint_positions()[frames]
    np.testing.assert_allclose(f.body_pos.numpy(), fk, atol=1e-6)
    np.testing.assert_allclose(f.hinge_pos.numpy(), ref.hinges[frames], atol=1e-6)
    np.testing.assert_allclose(f.object_pos.numpy(), example_sequence().object_pos[frames], atol=1e-6)


def test_restart_from_saved_state_is_bit_exact():
    backend, ref, frames = _setup()
    for k in range(3):
        backend.step(_targets(ref, frames, k))
    saved = backend.get_state()
    for k in range(3, 6):
        backend.step(_targets(ref, frames, k))
    uninterrupted = backend.get_state()
    # a second backend, envs in another order, restarted from the saved states
    other = MujocoCPUBackend(example_scene(), backend.num_envs, SimConfig(num_threads=1))
    perm = np.array([2, 0, 3, 1])
    other.set_state(np.arange(4), saved[perm])
    for k in range(3, 6):
        other.step(_targets(ref, frames[perm], k))
    np.testing.assert_array_equal(other.get_state(), uninterrupted[perm])
    # the same backend, rewound in place
    backend.set_state(np.arange(4), saved)
    for k in range(3, 6):
        backend.step(_targets(ref, frames, k))
    np.testing.assert_array_equal(backend.get_state(), uninterrupted)


def test_matches_plain_mj_step_and_frame_is_not_lagged():
    backend, ref, frames = _setup(2)
    backend.step(_targets(ref, frames, 1))
    start = backend.get_state()
    targets = _targets(ref, frames, 2)
    backend.step(targets)
    f = backend.frame()
    assert float(f.max_contact_force.min()) > 0  # standing: the feet press on the ground
    model = backend.model
    for e in range(2):
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, start[e], STATE_SPEC)
        data.ctrl[:] = targets[e].numpy()
        mujoco.mj_step(model, data)
        mujoco.mj_step(model, data)
        state = np.empty(backend.state_dim)
        mujoco.mj_getState(model, data, state, STATE_SPEC)
        np.testing.assert_array_equal(backend.get_state([e])[0], state)
        # contact forces: those of the last substep (its mj_forward), as the backend reports them
        s = backend.sensors
        np.testing.assert_allclose(f.max_contact_force[e].item(), np.linalg.norm(data.sensordata[s.max_contact]), rtol=1e-6)
        np.testing.assert_allclose(f.hand_force[e].numpy(), np.linalg.norm(data.sensordata[s.hand_force], axis=-1),
                                   rtol=1e-6, atol=1e-6)
        mujoco.mj_kinematics(model, data)  # kinematics of the state after the step
        np.testing.assert_allclose(f.body_pos[e].numpy(), data.xpos[backend.scene.joint_body], atol=1e-6)


def test_nan_env_is_flagged_and_others_unaffected():
    backend, ref, frames = _setup()
    clean, _, _ = _setup()
    bad = backend.get_state([1])
    bad[0, backend.layout.qvel.start + 10] = np.nan
    backend.set_state(np.array([1]), bad)
    assert backend.frame().finite.tolist() == [True, False, True, True]
    for k in range(3):
        backend.step(_targets(ref, frames, k))
        clean.step(_targets(ref, frames, k))
    f = backend.frame()
    assert f.finite.tolist() == [True, False, True, True]
    keep = np.array([0, 2, 3])
    np.testing.assert_array_equal(backend.get_state(keep), clean.get_state(keep))
    # a reset brings the env back
    backend.set_state(np.array([1]), ref.states[[0]])
    assert bool(backend.frame().finite[1])


def test_exploding_velocity_is_flagged():
    backend, _, _ = _setup()
    state = backend.get_state([2])
    state[0, backend.layout.qvel.start + backend.layout.hinge_dof[5, 0]] = 10 * backend.cfg.max_abs_qvel
    backend.set_state(np.array([2]), state)
    assert backend.frame().finite.tolist() == [True, True, False, True]


def test_factory_builds_the_configured_backend():
    import pytest

    from repho.errors import RephoError
    from repho.sim.factory import make_backend

    backend = make_backend(example_scene(), 2, SimConfig(num_threads=1))
    assert isinstance(backend, MujocoCPUBackend) and backend.num_envs == 2
    with pytest.raises(RephoError, match="unknown backend"):
        make_backend(example_scene(), 2, SimConfig(backend="nope"))


def test_reset_without_contact_forces_reads_zero_forces_and_steps_the_same():
    """set_state(contact_forces=False) skips the contact solve: same positions and velocities, zero
    contact forces until the env's next step, and the step itself is unchanged (bit-exact)."""
    full, ref, frames = _setup()
    lean = MujocoCPUBackend(example_scene(), full.num_envs, SimConfig(num_threads=2))
    ids = np.arange(full.num_envs)
    lean.set_state(ids, ref.states[frames], contact_forces=False)
    a, b = full.frame(), lean.frame()
    for name in ("body_pos", "body_quat", "body_linvel", "body_angvel", "object_pos", "hinge_pos", "hinge_vel"):
        torch.testing.assert_close(getattr(b, name), getattr(a, name), rtol=0, atol=0, msg=name)
    assert float(a.max_contact_force.max()) > 0  # standing: the feet press on the ground
    assert float(b.max_contact_force.abs().max()) == 0.0 and float(b.hand_force.abs().max()) == 0.0
    # one env reset lean among stepped ones: only its forces read zero
    full.step(_targets(ref, frames, 1))
    lean.step(_targets(ref, frames, 1))
    np.testing.assert_array_equal(lean.get_state(), full.get_state())
    torch.testing.assert_close(lean.frame().hand_force, full.frame().hand_force, rtol=0, atol=0)
    lean.set_state(np.array([2]), ref.states[frames[2:3]], contact_forces=False)
    f = lean.frame()
    assert float(f.max_contact_force[2]) == 0.0
    torch.testing.assert_close(f.max_contact_force[[0, 1, 3]], full.frame().max_contact_force[[0, 1, 3]], rtol=0, atol=0)


def test_frame_of_some_envs_equals_rows_of_the_full_frame():
    backend, ref, frames = _setup()
    backend.step(_targets(ref, frames, 1))
    ids = np.array([3, 1])
    part, whole = backend.frame(ids), backend.frame()
    for name in SimFrame.__dataclass_fields__:
        torch.testing.assert_close(getattr(part, name), getattr(whole, name)[torch.as_tensor(ids)], rtol=0, atol=0,
                                   msg=name)


def test_persistent_and_per_thread_data_give_identical_runs():
    """SimConfig.persistent only changes where MuJoCo keeps its work arrays: a persistent batch reuses
    the position / velocity stages computed for the frame in its next step, including after resets
    that wrote new states into some envs between steps."""
    scene, seq = example_scene(), example_sequence()
    ref = reference_states(seq, StateLayout.from_scene(scene))
    frames = np.array([0, 30, 60, 90, 120, 150])
    runs = [MujocoCPUBackend(scene, len(frames), SimConfig(num_threads=2, persistent=p)) for p in (True, False)]
    for backend in runs:
        backend.set_state(np.arange(len(frames)), ref.states[frames])
    for k in range(6):
        for backend in runs:
            if k == 2:
                backend.set_state(np.array([4, 1]), ref.states[[10, 100]], contact_forces=False)
            if k == 4:
                backend.set_state(np.array([0]), ref.states[[50]], contact_forces=True)
            backend.step(_targets(ref, frames, k))
        np.testing.assert_array_equal(runs[0].get_state(), runs[1].get_state())
        a, b = runs[0].frame(), runs[1].frame()
        for name in SimFrame.__dataclass_fields__:
            torch.testing.assert_close(getattr(a, name), getattr(b, name), rtol=0, atol=0, msg=name)
    assert runs[0]._batch.persistent and not runs[1]._batch.persistent


def test_stepping_some_envs_leaves_the_others_and_steps_them_as_a_full_step_would():
    """step(targets, env_ids): the listed envs advance exactly as in a step of all envs (a step
    depends only on the env's own state row), the others keep their state; the frame describes both."""
    some, ref, frames = _setup()
    full, _, _ = _setup()
    before = some.get_state()
    ids = np.array([3, 1])
    some.step(_targets(ref, frames, 1), ids)
    full.step(_targets(ref, frames, 1))
    np.testing.assert_array_equal(some.get_state(ids), full.get_state(ids))
    np.testing.assert_array_equal(some.get_state([0, 2]), before[[0, 2]])
    f, g = some.frame(), full.frame()
    torch.testing.assert_close(f.body_pos[[1, 3]], g.body_pos[[1, 3]], rtol=0, atol=0)
    assert not torch.equal(f.body_pos[0], g.body_pos[0])
    # the skipped envs step on later exactly as envs that were never interrupted from that state
    some.step(_targets(ref, frames, 2))
    fresh = MujocoCPUBackend(example_scene(), 1, SimConfig(num_threads=1))
    fresh.set_state(np.array([0]), before[[0]])
    fresh.step(_targets(ref, frames, 2)[[0]])
    np.testing.assert_array_equal(some.get_state([0]), fresh.get_state())
