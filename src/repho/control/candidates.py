"""One batch of candidates: n start states, n offset sequences, simulated together over a horizon.

All candidates of a batch are stepped together through one :class:`repho.sim.backend.SimBackend`
(all cores). Each step the PD targets are the reference's hinge angles at the frame the step
reaches plus the candidate's offset; then the S.6 rules (:mod:`repho.task.terminations`, the very
functions the tracking env uses) and the cost (:mod:`repho.control.cost`) are evaluated on the
new state. A candidate that trips a rule (or goes non-finite) inside the window is dead; in the
look-ahead it pays :attr:`repho.control.config.CostConfig.lookahead_failure` and stops counting.

Only candidates whose result can still matter are simulated: a dead one, and one that failed in its
look-ahead, are no longer stepped (their rows are never read again), so the search is the one that
steps every candidate to the end, bit-exact (tested). Where the search is stuck, most candidates
die early: on the first 100 frames of the ``medium`` noisy plastic box 000 (6 backtracks) it
simulated 0.45 of the candidate steps and took 175 s against 333 (docs/tracking.md, "Candidates
out of the running").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from repho.control import cost as C
from repho.control.config import CostConfig, TrackerConfig
from repho.control.grip import grip_offsets
from repho.control.hand_space import hand_directions
from repho.control.load import load_offsets
from repho.control.reach import EliteReach, reach_offsets
from repho.sim.backend import SimBackend
from repho.task import terminations as T
from repho.task.config import TaskConfig
from repho.task.observations import phys_state_from_frame
from repho.task.reference import Reference, direction_index
from repho.sim.state import StateLayout


@dataclass(frozen=True, eq=False)
class BatchOutcome:
    """What n candidates did over one horizon (numpy; W = steps of the window)."""

    cost: np.ndarray
    """(n,) float64 window cost + weighted look-ahead cost (+ look-ahead failure penalty)."""
    alive: np.ndarray
    """(n,) bool, no S.6 rule fired and the physics stayed finite inside the window."""
    failed_rule: np.ndarray
    """(n,) object array: the rule that killed a dead candidate (``object``, ``contact``,
    ``root_height``, ``joints``, ``nonfinite``), "" for the living."""
    targets: np.ndarray
    """(n, W, 153) float64 PD targets of the window steps (what the backend was given)."""
    states: np.ndarray
    """(n, W, S) float64 state after each window step."""
    hand_contact: np.ndarray
    """(n, W, 2) bool simulated hand-object contact of each window step."""
    step_cost: np.ndarray
    """(n, W) float64 cost of each window step."""
    counters: np.ndarray
    """(n, 2) int S.6 (ii) contact-loss counters after the window."""
    root_cost: np.ndarray
    """(n,) float64 the unweighted root-position term summed over the steps ``cost`` counts (the
    look-ahead's x ``lookahead_weight``): ``cost + w * root_cost`` is the cost with the root-position
    weight raised by w (the search's anchored elites, ``TrackerConfig.anchored_elites``)."""


class CandidateSimulator:
    """Simulates batches of candidates of one reference and direction on one backend."""

    def __init__(self, backend: SimBackend, reference: Reference, task: TaskConfig, cost: CostConfig,
                 body_masses: np.ndarray, substeps: int, target_bias: np.ndarray | None = None,
                 hand_directions: np.ndarray | None = None, reach_bias: np.ndarray | None = None,
                 elite_reach: EliteReach | None = None) -> None:
        """``body_masses`` (52,) kg of the SMPL-H bodies; ``substeps`` physics steps per control step
        (for the physics-step count only); ``target_bias`` (T, 153) offsets added to every
        candidate's PD targets at each reference frame (the load feed-forward), None for none;
        ``hand_directions`` (T, 7, 153) the task-space search directions of
        :func:`repho.control.hand_space.hand_directions` (the search samples along them), None for
        none; ``reach_bias`` (T, 153) the reach feed-forward of :mod:`repho.control.reach`, added
        like ``target_bias`` but only on frames whose target is still the input's (not
        ``reference.replaced``), None for none; ``elite_reach`` the closed-loop reach
        (:meth:`elite_bias`), None for none."""
        self.backend = backend
        self.hand_directions = hand_directions
        self.target_bias = None if target_bias is None else np.asarray(target_bias, dtype=np.float64)
        self.reach_bias = None if reach_bias is None else np.asarray(reach_bias, dtype=np.float64)
        self.elite_reach = elite_reach
        self.substeps = int(substeps)
        self.reference = reference
        self.task = task
        self.cost = cost
        self.capacity = int(backend.num_envs)
        self.masses = torch.as_tensor(body_masses, dtype=torch.float32)
        self.dt = 1.0 / reference.fps
        self.root_velocity = root_velocity_table(reference)
        self.physics_steps = 0
        """Physics steps simulated so far (candidate control steps x substeps)."""
        self.control_steps = 0
        """Candidate control steps simulated so far: a candidate is stepped while its result can
        count (alive in its window, not yet failed in its look-ahead), so a batch of n candidates
        over H steps simulates at most n x H."""

    def targets_changed(self) -> None:
        """Call after the reference's targets were replaced (B_track update): the reference root
        velocities of the cost are derived from them."""
        self.root_velocity = root_velocity_table(self.reference)

    def nominal_targets(self, reached: int, direction: int) -> np.ndarray:
        """(153,) float64 PD targets of a zero offset on the step that reaches frame ``reached``:
        the reference's hinges there, plus the feed-forwards (a candidate's targets are these plus
        its offsets)."""
        d = int(direction_index(direction))
        nominal = self.reference.hinge[d, reached].reshape(-1).double().numpy()
        if self.target_bias is not None:
            nominal = nominal + self.target_bias[reached]
        if self.reach_bias is not None and not self.reference.replaced[d, reached]:
            nominal = nominal + self.reach_bias[reached]
        return nominal

    def elite_bias(self, states: np.ndarray, frame: int, direction: int) -> np.ndarray | None:
        """(n, 153) the closed-loop reach offsets of start states ``states`` (n, S) at reference
        frame ``frame``, for the window that starts there: each palm the reference holds with on the
        window's first step moved onto the object of its own state. None where there is no closed-loop
        reach, or the target of that step was replaced by B_track (``reference.replaced``)."""
        reached = frame + direction
        if self.elite_reach is None or self.reference.replaced[int(direction_index(direction)), reached]:
            return None
        holds = self.reference.contact[reached].cpu().numpy().astype(bool)
        return self.elite_reach.offsets(states, holds) if holds.any() else None

    def run(self, states: np.ndarray, counters: np.ndarray, frame: int, direction: int,
            offsets: np.ndarray, window: int, bias: np.ndarray | None = None) -> BatchOutcome:
        """Simulate n <= capacity candidates.

        Args:
            states: (n, S) start states (at reference frame ``frame``).
            counters: (n, 2) S.6 (ii) counters at the start.
            frame: reference frame of the start states.
            direction: +1 forward, -1 backward (the reference is time-reversed, physics runs forward).
            offsets: (n, H, 153) PD-target offsets per step; H = window + look-ahead (the caller
                has already cut H at the end of the sequence).
            window: W <= H, the steps that count as the window (the rest is look-ahead).
            bias: (n, 153) per-candidate target offsets held over all steps and not charged by the
                offset cost (the closed-loop reach, :meth:`elite_bias`), None for none.
        """
        n, horizon = offsets.shape[0], offsets.shape[1]
        if n > self.capacity or not 1 <= window <= horizon:
            raise ValueError(f"batch of {n} (capacity {self.capacity}), window {window}, horizon {horizon}")
        before = torch.get_num_threads()
        torch.set_num_threads(max(1, self.task.torch_threads))
        try:
            with torch.no_grad():
                return self._run(states, counters, frame, direction, offsets, window, bias)
        finally:
            torch.set_num_threads(before)

    def _run(self, states, counters, frame, direction, offsets, window, bias) -> BatchOutcome:
        n, horizon = offsets.shape[0], offsets.shape[1]
        e = self.capacity
        ids = np.arange(e)
        # unused envs repeat candidate 0 (the batch is stepped whole); their results are dropped
        pad = np.arange(e) % n
        self.backend.set_state(ids, states[pad], contact_forces=False)
        ref, term = self.reference, self.task.termination
        dirs = torch.full((e,), direction, dtype=torch.long)
        counter = torch.as_tensor(np.asarray(counters)[pad], dtype=torch.long)
        prev_hinge_vel = self.backend.frame().hinge_vel.reshape(e, -1).clone()
        total = torch.zeros(e, dtype=torch.float64)
        root_total = torch.zeros(e, dtype=torch.float64)
        alive = torch.ones(e, dtype=torch.bool)          # alive inside the window
        counting = torch.ones(e, dtype=torch.bool)       # still accumulating cost
        rule_hit = np.full(e, "", dtype=object)
        targets_out = np.empty((n, window, offsets.shape[2]))
        states_out = np.empty((n, window, self.backend.state_dim))
        contact_out = np.empty((n, window, 2), dtype=bool)
        step_cost = np.empty((n, window))
        counters_out = np.empty((n, 2), dtype=np.int64)
        d = int(direction_index(direction))
        real = ids < n  # the padding repeats candidate 0 and is never stepped
        simulated = 0
        for k in range(horizon):
            reached = frame + direction * (k + 1)
            f = torch.full((e,), reached, dtype=torch.long)
            targets = self.nominal_targets(reached, direction)[None] + offsets[pad, k]
            if bias is not None:
                targets = targets + bias[pad]
            # only candidates whose result can still count are simulated: alive in the window, still
            # scored in the look-ahead (the others' rows are stale and never read)
            active = np.flatnonzero((alive if k < window else counting).numpy() & real)
            self.backend.step(targets, active)
            simulated += active.size
            sim = self.backend.frame()
            phys = phys_state_from_frame(sim, ref.field)
            rf = ref.frames(f, dirs)
            hand_contact = sim.hand_force > self.task.contact_force_threshold
            counter = T.contact_loss_update(counter, rf.contact, hand_contact)
            joints_d = T.mean_distance(phys.body_pos, rf.body_pos)
            object_d = T.mean_distance(ref.world_points(phys.object_pos, phys.object_rot, term.num_object_points),
                                       ref.reference_points(f, dirs, term.num_object_points))
            rules = T.failures_from_distances(joints_d, object_d, counter, phys.body_pos[:, 0, 2], term)
            rules["nonfinite"] = T.physics_failed(sim.finite, phys.body_linvel, phys.body_angvel, term.max_body_speed)
            failed = torch.stack(list(rules.values())).any(dim=0)
            hinge_vel = phys.hinge_vel.reshape(e, -1)
            cp = ref.contact_points_at(f, dirs)
            terms = C.state_terms(phys, rf, phys.body_linvel[:, 0], self.root_velocity[d, reached].expand(e, 3),
                                  hand_contact, (hinge_vel - prev_hinge_vel) / self.dt, self.masses,
                                  ref.paired_points(cp, phys.object_pos, phys.object_rot), cp, self.cost)
            step = (C.weighted_sum(terms, self.cost) + C.offset_cost(torch.as_tensor(offsets[pad, k]), self.cost)
                    + C.margin_cost(joints_d, object_d, term, self.cost)).double()
            step = torch.nan_to_num(step, nan=1e9, posinf=1e9)
            root = torch.nan_to_num(terms["root_position"].double(), nan=1e9, posinf=1e9)
            prev_hinge_vel = hinge_vel
            if k < window:
                newly = failed & alive
                for name, hit in rules.items():
                    rule_hit[(newly & hit).numpy() & (rule_hit == "")] = name
                alive &= ~failed
                total += torch.where(alive, step, torch.zeros_like(step))
                root_total += torch.where(alive, root, torch.zeros_like(root))
                targets_out[:, k] = targets[:n]
                states_out[:, k] = self.backend.get_state(ids[:n])
                contact_out[:, k] = hand_contact[:n].numpy()
                step_cost[:, k] = step[:n].numpy()
                if k == window - 1:
                    counters_out[:] = counter[:n].numpy()
                    counting = alive.clone()
            else:
                fail_now = failed & counting
                total += torch.where(counting & ~failed, self.cost.lookahead_weight * step, torch.zeros_like(step))
                root_total += torch.where(counting & ~failed, self.cost.lookahead_weight * root, torch.zeros_like(root))
                total += fail_now.double() * self.cost.lookahead_failure
                counting &= ~failed
        self.control_steps += simulated
        self.physics_steps += simulated * self.substeps
        return BatchOutcome(
            cost=total[:n].numpy().copy(), alive=alive[:n].numpy().copy(), failed_rule=rule_hit[:n].copy(),
            targets=targets_out, states=states_out, hand_contact=contact_out, step_cost=step_cost,
            counters=counters_out, root_cost=root_total[:n].numpy().copy(),
        )


def root_velocity_table(reference: Reference) -> torch.Tensor:
    """(2, T, 3) reference root linear velocity per direction, from central differences of each
    direction's root targets (one-sided at the ends); backward in the reversed time, so negated."""
    out = []
    for d, sign in ((0, 1.0), (1, -1.0)):
        pos = reference.body_pos[d, :, 0].double().numpy()
        vel = np.gradient(pos, 1.0 / reference.fps, axis=0) if pos.shape[0] > 1 else np.zeros_like(pos)
        out.append(sign * vel)
    return torch.as_tensor(np.stack(out), dtype=torch.float32)


def make_simulator(backend: SimBackend, scene, reference: Reference, task: TaskConfig, cfg: TrackerConfig,
                   substeps: int) -> CandidateSimulator:
    """The :class:`CandidateSimulator` of a scene (a :class:`repho.assets.scene.Scene`): its body
    masses, the feed-forwards of the reference, the load (``cfg.load_compensation``), the grip
    (``cfg.grip_force``) and the reach to the object's surface (``cfg.reach_surface``), and the
    hands' task-space directions where ``cfg.hand_sigma`` or ``cfg.squeeze_sigma`` is on."""
    masses = scene.model.body_mass[np.asarray(scene.joint_body)]
    layout = StateLayout.from_scene(scene)
    states = reference.kinematic_states(np.arange(reference.num_frames), 1)
    contact = reference.contact.cpu().numpy()
    directions = None
    if cfg.hand_sigma > 0 or cfg.squeeze_sigma > 0:
        directions = hand_directions(scene.model, layout, states, contact)
    reach, elite_reach = None, None
    if cfg.reach_surface and cfg.reach_closed_loop:
        elite_reach = EliteReach(scene.model, layout, cfg.reach_gap, cfg.reach_max_shift)
    elif cfg.reach_surface:
        reach = reach_offsets(scene.model, layout, states, contact, cfg.reach_gap, cfg.reach_max_shift,
                              cfg.reach_smoothing_frames)
    return CandidateSimulator(backend, reference, task, cfg.cost, masses, substeps, target_bias(scene, reference, cfg),
                              directions, reach, elite_reach)


def target_bias(scene, reference: Reference, cfg: TrackerConfig) -> np.ndarray | None:
    """(T, 153) feed-forward PD-target offsets per reference frame (forward time), None where both
    feed-forwards are off."""
    if not cfg.load_compensation and cfg.grip_force <= 0:
        return None
    t = reference.num_frames
    layout = StateLayout.from_scene(scene)
    states = reference.kinematic_states(np.arange(t), 1)
    contact = reference.contact.cpu().numpy()
    bias = np.zeros((t, scene.model.nu))
    if cfg.load_compensation:
        bias += load_offsets(scene.model, layout, states, contact, reference.object_pos[0].double().cpu().numpy(),
                             reference.fps, cfg.lift_height)
    if cfg.grip_force > 0:
        bias += grip_offsets(scene.model, layout, states, contact, cfg.grip_force)[0]
    return bias
