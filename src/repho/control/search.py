"""The search: windows of control steps, refinement rounds, elites, retries and backtracking.

At a window boundary the search holds K elite simulator states (full state rows) at one reference
frame. For the window it simulates candidates that start from the elites round-robin
(:mod:`repho.control.candidates`), their PD targets the reference plus offsets
(:mod:`repho.control.offsets`, plus, where switched on, displacements of the hands that hold the
object, :mod:`repho.control.hand_space`): round 1 around each elite's own plan carried over from
the last window (pulled towards the reference by :attr:`TrackerConfig.warm_decay`), later rounds
around the best candidates so far with smaller offsets (cross-entropy method). The K best
survivors, over all rounds, become the next boundary's elites (with
:attr:`TrackerConfig.anchored_elites`, some of them the best by a cost that holds the root
harder, :func:`_merge`). When no candidate survives a window, it retries with wider offsets and
more samples; when that fails too, it backtracks and searches the earlier windows again, wider
and with fresh samples: one window back after the first failure at a frame, n windows after the
n-th, up to :attr:`TrackerConfig.max_backtracks` windows over the clip; then it gives up and says
where and why.

Every random draw comes from a generator seeded by (seed, direction, frame, visit, retry, round,
batch), so a run is deterministic for a seed and, since the backend is bit-exact for any thread
count, for any number of threads; :class:`SearchState` holds all that a resumed run needs.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from repho.control.candidates import BatchOutcome, CandidateSimulator
from repho.control.config import TrackerConfig
from repho.control.hand_space import direction_sigmas, knot_frames, sample_task_offsets
from repho.control.offsets import hinge_sigmas, interpolation_matrix, offsets_over_horizon, sample_knots, shifted_mean
from repho.control.result import TrackResult

START = -1
"""Node id of the start state; the start alternatives are -2, -3, ... (:func:`start_id`)."""


def start_id(i: int) -> int:
    """Node id of start state ``i`` (0: the start state, 1...: its alternatives)."""
    return START - i


def is_start(nid: int) -> bool:
    """Whether node id ``nid`` is a start state (the start state or an alternative), not a node."""
    return nid < 0


@dataclass
class Node:
    """One committed window of one elite: the steps it simulated and where it came from."""

    parent: int
    """Node id of the window before (a start state's id, :func:`start_id`, for the first)."""
    frame: int
    """Reference frame reached at the window's end."""
    targets: np.ndarray
    """(W, 153) PD targets of its steps."""
    states: np.ndarray
    """(W, S) state after each step."""
    hand_contact: np.ndarray
    """(W, 2) bool hand-object contact after each step."""
    step_cost: np.ndarray
    """(W,) cost of each step."""
    counters: np.ndarray
    """(2,) S.6 (ii) counters at the end."""
    knots: np.ndarray
    """(knots, 153) offset knots of the plan it was chosen with (warm start of the next window)."""
    horizon: int
    """Steps that plan spanned (window + look-ahead, cut at the clip's end)."""


@dataclass
class Boundary:
    """The elites at a window boundary, best first."""

    frame: int
    """Reference frame of the elite states."""
    nodes: list[int]
    """Node ids of the elites (start states: :func:`start_id`)."""


@dataclass
class SearchState:
    """Everything a search needs to continue exactly where it was (saved at window boundaries)."""

    direction: int
    """+1 forward, -1 backward."""
    start_frame: int
    """Reference frame of the start state."""
    end_frame: int
    """Last frame to reach (inclusive)."""
    start_state: np.ndarray
    """(S,) the start state."""
    seed: int
    """Seed of every draw."""
    nodes: list[Node] = field(default_factory=list)
    """Every committed window of every elite."""
    stack: list[Boundary] = field(default_factory=list)
    """Boundaries from the start to the current one (backtracking pops)."""
    visits: dict[int, int] = field(default_factory=dict)
    """Frame -> times the window starting there was searched."""
    backtracks: int = 0
    """Backtracks so far."""
    stopped: str = ""
    """"" while running; else why it stopped (:data:`END`, a budget, or the failure message)."""
    control_steps: int = 0
    """Candidate control steps simulated so far (all runs of this search together)."""
    physics_steps: int = 0
    """Physics steps simulated so far."""
    seconds: float = 0.0
    """Wall time spent searching so far (all runs of this search together)."""
    windows: int = 0
    """Windows searched (committed or not)."""
    failed_by: tuple[str, ...] = ()
    """When it gave up: the S.6 rules (and ``nonfinite``) that killed the last window's candidates,
    most frequent first; () otherwise."""
    stall_frame: int = -1
    """Boundary frame of the last window no candidate survived after all its retries (what made
    it backtrack or give up); -1 while there was none. With :attr:`stall_deaths` it says where and
    why a search that ran out of time was stuck."""
    stall_deaths: dict[str, int] = field(default_factory=dict)
    """That window's candidates killed per S.6 rule (and ``nonfinite``), over all its tries."""
    start_alternatives: np.ndarray | None = None
    """(m, S) other states to start from at the start frame, elites of the start boundary beside
    :attr:`start_state` (ids ``start_id(1)``...): the same positions with other velocity estimates
    (:mod:`repho.control.start_velocity`), so that the first windows choose the start velocity by
    their cost; None: the start state alone."""
    start_plan: np.ndarray | None = None
    """(knots, 153) PD-target offset knots the first window's candidates are drawn around (and the
    start elite's unperturbed candidate follows); None = zeros, the reference's own targets. A
    DAgger label search starts from the policy's own action this way (rl/dagger.py)."""

    @property
    def frame(self) -> int:
        """Reference frame of the current boundary."""
        return self.stack[-1].frame

    def start_of(self, nid: int) -> np.ndarray:
        """(S,) the start state of id ``nid`` (:func:`start_id`)."""
        i = START - nid
        return self.start_state if i == 0 else self.start_alternatives[i - 1]


END = "end_of_sequence"
"""``SearchState.stopped`` when the last frame was reached."""
BUDGET = "budget"
"""``SearchState.stopped`` when the time budget ran out first."""
FRAME_LIMIT = "max_frames"
"""``SearchState.stopped`` when the frames asked for (``max_frames``) were tracked."""
YIELDED = "yielded"
"""``SearchState.stopped`` when the search stopped at a backtrack because it was asked to
(``stop_at_backtrack``): it goes on from there when run again, like after :data:`BUDGET`."""
CONTINUABLE = (BUDGET, FRAME_LIMIT, YIELDED)
"""Stop reasons after which running the search again goes on from where it stopped."""


@dataclass(frozen=True)
class Progress:
    """Shown to the user after each window."""

    frame: int
    """Reference frame reached."""
    frames_done: int
    """Frames tracked so far."""
    frames_total: int
    """Frames to track."""
    elites: int
    """Elites alive at the boundary."""
    samples_per_s: float
    """Candidate control steps per second over the run."""
    seconds: float
    """Wall time so far."""
    backtracks: int
    """Backtracks so far."""


@dataclass(frozen=True)
class _Pool:
    """The best survivors of a window so far, best first (at most K)."""

    cost: np.ndarray
    """(m,) cost of each survivor."""
    elite: np.ndarray
    """(m,) index of the elite it started from."""
    knots: np.ndarray
    """(m, knots, 153) its offset knots."""
    outcome: BatchOutcome
    """Its simulated window."""

    @property
    def size(self) -> int:
        return int(self.cost.shape[0])


def new_search(start_state: np.ndarray, start_frame: int, end_frame: int, direction: int, seed: int,
               start_plan: np.ndarray | None = None, start_alternatives: np.ndarray | None = None) -> SearchState:
    """A search at its start: its elites the start state and ``start_alternatives`` (m, S), None
    for none (:attr:`SearchState.start_alternatives`; ``start_plan``: :attr:`SearchState.start_plan`)."""
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction}")
    if (end_frame - start_frame) * direction < 0:
        raise ValueError(f"end frame {end_frame} lies behind start frame {start_frame} for direction {direction}")
    start_state = np.asarray(start_state, dtype=np.float64).copy()
    alternatives = None
    if start_alternatives is not None and len(start_alternatives):
        alternatives = np.asarray(start_alternatives, dtype=np.float64).copy()
        if alternatives.ndim != 2 or alternatives.shape[1] != start_state.shape[0]:
            raise ValueError(f"start alternatives of shape {alternatives.shape}, expected (m, {start_state.shape[0]})")
    starts = 1 + (0 if alternatives is None else alternatives.shape[0])
    return SearchState(direction=direction, start_frame=int(start_frame), end_frame=int(end_frame),
                       start_state=start_state, seed=int(seed),
                       stack=[Boundary(int(start_frame), [start_id(i) for i in range(starts)])],
                       start_alternatives=alternatives,
                       start_plan=None if start_plan is None else np.asarray(start_plan, dtype=np.float64).copy())


class SamplingTracker:
    """Runs a :class:`SearchState` forward with a :class:`CandidateSimulator`."""

    def __init__(self, simulator: CandidateSimulator, cfg: TrackerConfig) -> None:
        self.sim = simulator
        self.cfg = cfg
        self.sigma = hinge_sigmas(cfg.sigmas)

    # ------------------------------------------------------------------------------ driving
    def run(self, state: SearchState, budget_s: float | None = None, max_frames: int | None = None,
            on_window: Callable[[SearchState], None] | None = None,
            on_progress: Callable[[Progress], None] | None = None, stop_at_backtrack: bool = False) -> SearchState:
        """Search until the end frame, a failure, or the budget (seconds of this call; frames
        tracked in all). ``on_window`` is called at each new boundary (checkpointing).
        ``stop_at_backtrack``: also stop (:data:`YIELDED`) right after this call's first backtrack."""
        started = time.perf_counter()
        base_seconds = state.seconds
        steps_before = state.control_steps
        backtracks_before = state.backtracks
        total = abs(state.end_frame - state.start_frame)
        while not state.stopped:
            done = abs(state.frame - state.start_frame)
            if state.frame == state.end_frame:
                state.stopped = END
                break
            elapsed = time.perf_counter() - started
            if max_frames is not None and done >= max_frames:
                state.stopped = FRAME_LIMIT
                break
            if budget_s is not None and elapsed >= budget_s:
                state.stopped = BUDGET
                break
            self.window(state)
            if stop_at_backtrack and not state.stopped and state.backtracks > backtracks_before:
                state.stopped = YIELDED
            state.seconds = base_seconds + (time.perf_counter() - started)
            if on_window is not None:
                on_window(state)
            if on_progress is not None:
                rate = (state.control_steps - steps_before) / max(time.perf_counter() - started, 1e-9)
                on_progress(Progress(state.frame, abs(state.frame - state.start_frame), total,
                                     len(state.stack[-1].nodes), rate, state.seconds, state.backtracks))
        state.seconds = base_seconds + (time.perf_counter() - started)
        return state

    def window(self, state: SearchState) -> None:
        """Search the window at the current boundary once: commit it, backtrack, or stop."""
        boundary = state.stack[-1]
        f = boundary.frame
        visit = state.visits.get(f, 0)
        first_level = min(visit, self.cfg.retries)
        deaths: dict[str, int] = {}
        pool = None
        for level in range(first_level, self.cfg.retries + 1):
            pool = self._search(state, boundary, visit, level, deaths)
            if pool is not None:
                break
        # the state changes only from here on, so an interrupt above leaves it at the boundary
        state.visits[f] = visit + 1
        state.windows += 1
        if pool is not None:
            self._commit(state, boundary, pool)
            return
        state.stall_frame, state.stall_deaths = f, dict(deaths)
        depth = min(visit + 1, len(state.stack) - 1, self.cfg.max_backtracks - state.backtracks)
        if depth > 0:  # the n-th failure at this frame goes n windows back
            del state.stack[-depth:]
            state.backtracks += depth
            return
        state.failed_by = tuple(ranked_deaths(deaths))
        state.stopped = (f"no candidate survived the window after frame {f} "
                         f"({self.cfg.retries + 1 - first_level} tries, {state.backtracks} backtracks used; "
                         f"candidates failed by: {deaths_text(deaths)})")

    # ------------------------------------------------------------------------------ one window
    def _elites(self, state: SearchState, boundary: Boundary) -> tuple[np.ndarray, np.ndarray, list[Node | None]]:
        states, counters, nodes = [], [], []
        for nid in boundary.nodes:
            if is_start(nid):
                states.append(state.start_of(nid))
                counters.append(np.zeros(2, dtype=np.int64))
                nodes.append(None)
            else:
                node = state.nodes[nid]
                states.append(node.states[-1])
                counters.append(node.counters)
                nodes.append(node)
        return np.stack(states), np.stack(counters), nodes

    def _search(self, state: SearchState, boundary: Boundary, visit: int, level: int,
                deaths: dict[str, int]) -> _Pool | None:
        """One try at a window (``level`` 0 = first, then wider); the best survivors or None.
        Changes nothing in ``state`` but its step counters."""
        cfg = self.cfg
        f, direction = boundary.frame, state.direction
        remaining = abs(state.end_frame - f)
        window = min(cfg.window, remaining)
        horizon = min(cfg.horizon, remaining)
        weights = interpolation_matrix(cfg.knots, horizon)
        elite_states, elite_counters, elite_nodes = self._elites(state, boundary)
        start = np.zeros((cfg.knots, self.sigma.size)) if state.start_plan is None else state.start_plan
        if start.shape != (cfg.knots, self.sigma.size):
            raise ValueError(f"start plan of shape {start.shape}, expected ({cfg.knots}, {self.sigma.size})")
        warm = warm_starts(elite_nodes, start, weights, cfg.warm_decay)
        retry_scale = cfg.retry_sigma_scale ** level
        sigma = self.sigma * retry_scale
        task_dirs, task_sigma = None, direction_sigmas(cfg.hand_sigma, cfg.squeeze_sigma)
        if self.sim.hand_directions is not None and task_sigma.any():
            task_dirs = self.sim.hand_directions[knot_frames(f, direction, cfg.knots, horizon,
                                                             self.sim.hand_directions.shape[0])]
        reach = self.sim.elite_bias(elite_states, f, direction)
        batches = cfg.retry_sample_scale ** level
        n = cfg.samples
        steps_before, physics_before = self.sim.control_steps, self.sim.physics_steps
        pool: _Pool | None = None
        for rnd in range(cfg.rounds):
            for b in range(batches):
                rng = np.random.default_rng([state.seed, (1 - direction) // 2, f, visit, level, rnd, b])
                if rnd == 0 or pool is None or pool.size == 0:
                    elite = np.arange(n) % len(elite_nodes)
                    mean = warm[elite]
                    noise_scale = np.ones((n, 1, 1))
                    if b == 0:
                        noise_scale[: len(elite_nodes)] = 0.0  # each elite's own plan, unperturbed
                else:
                    parent = np.arange(n) % pool.size
                    elite = pool.elite[parent]
                    mean = pool.knots[parent]
                    noise_scale = np.ones((n, 1, 1))
                scale = cfg.refine_scale ** rnd * noise_scale
                knots = sample_knots(rng, mean, sigma * scale)
                if task_dirs is not None:  # drawn after the joint noise: off, the draws are unchanged
                    knots = knots + scale * sample_task_offsets(rng, task_dirs, task_sigma * retry_scale, n)
                out = self.sim.run(elite_states[elite], elite_counters[elite], f, direction,
                                   offsets_over_horizon(knots, weights), window,
                                   None if reach is None else reach[elite])
                for rule in out.failed_rule[~out.alive]:
                    deaths[rule] = deaths.get(rule, 0) + 1
                pool = _merge(pool, out, elite, knots, cfg.elites, cfg.anchored_elites,
                              cfg.anchored_root_position - cfg.cost.root_position)
        state.control_steps += self.sim.control_steps - steps_before
        state.physics_steps += self.sim.physics_steps - physics_before
        return pool if pool is not None and pool.size > 0 else None

    def _commit(self, state: SearchState, boundary: Boundary, pool: _Pool) -> None:
        out, ids = pool.outcome, []
        horizon = min(self.cfg.horizon, abs(state.end_frame - boundary.frame))
        for i in range(pool.size):
            parent = boundary.nodes[int(pool.elite[i])]
            state.nodes.append(Node(
                parent=parent, frame=boundary.frame + state.direction * out.targets.shape[1],
                targets=out.targets[i], states=out.states[i], hand_contact=out.hand_contact[i],
                step_cost=out.step_cost[i], counters=out.counters[i], knots=pool.knots[i], horizon=horizon,
            ))
            ids.append(len(state.nodes) - 1)
        state.stack.append(Boundary(boundary.frame + state.direction * out.targets.shape[1], ids))


def warm_starts(nodes: list[Node | None], start: np.ndarray, weights: np.ndarray, decay: float) -> np.ndarray:
    """(K, knots, 153) the mean of each elite's round-1 samples for the window whose (H, knots)
    interpolation is ``weights``: the plan its node was chosen with, continued past the steps it
    committed (:func:`repho.control.offsets.shifted_mean`) and scaled by ``decay``
    (:attr:`repho.control.config.TrackerConfig.warm_decay`); ``start`` (the search's start plan)
    for the start state (None)."""
    knots = weights.shape[1]
    return np.stack([
        start if node is None
        else decay * shifted_mean(node.knots[None], interpolation_matrix(knots, node.horizon), node.states.shape[0],
                                  weights)[0]
        for node in nodes
    ])


def _merge(pool: _Pool | None, out: BatchOutcome, elite: np.ndarray, knots: np.ndarray, keep: int,
           anchored: int = 0, extra_root: float = 0.0) -> _Pool:
    """The ``keep`` survivors kept of the living candidates of ``pool`` and ``out``: the
    ``keep - anchored`` of lowest cost, best first, then the ``anchored`` of lowest anchored cost
    (``cost + extra_root * root_cost``) among the rest, best first (ties: in ``pool`` then ``out``
    order). Merging batch by batch keeps, up to ties, what one selection over all of them would: a
    candidate left out once is worse by both costs than ones that stay."""
    alive = np.flatnonzero(out.alive)
    new = _Pool(cost=out.cost[alive], elite=elite[alive], knots=knots[alive], outcome=_rows(out, alive))
    if pool is not None:
        new = _Pool(cost=np.concatenate([pool.cost, new.cost]), elite=np.concatenate([pool.elite, new.elite]),
                    knots=np.concatenate([pool.knots, new.knots]), outcome=_concat(pool.outcome, new.outcome))
    by_cost = np.argsort(new.cost, kind="stable")
    order = by_cost[:keep - anchored]
    if anchored > 0:
        rest = by_cost[keep - anchored:]
        rest = np.sort(rest)  # back to arrival order, so that ties go to the earlier
        anchored_cost = new.cost[rest] + extra_root * new.outcome.root_cost[rest]
        order = np.concatenate([order, rest[np.argsort(anchored_cost, kind="stable")[:anchored]]])
    return _Pool(cost=new.cost[order], elite=new.elite[order], knots=new.knots[order],
                 outcome=_rows(new.outcome, order))


def _rows(out: BatchOutcome, idx: np.ndarray) -> BatchOutcome:
    return BatchOutcome(cost=out.cost[idx], alive=out.alive[idx], failed_rule=out.failed_rule[idx],
                        targets=out.targets[idx], states=out.states[idx], hand_contact=out.hand_contact[idx],
                        step_cost=out.step_cost[idx], counters=out.counters[idx], root_cost=out.root_cost[idx])


def _concat(a: BatchOutcome, b: BatchOutcome) -> BatchOutcome:
    return BatchOutcome(**{name: np.concatenate([getattr(a, name), getattr(b, name)])
                           for name in ("cost", "alive", "failed_rule", "targets", "states", "hand_contact",
                                        "step_cost", "counters", "root_cost")})


def ranked_deaths(deaths: dict[str, int]) -> dict[str, int]:
    """Candidates killed per S.6 rule (and ``nonfinite``), the most frequent rule first."""
    return dict(sorted(deaths.items(), key=lambda kv: -kv[1]))


def deaths_text(deaths: dict[str, int]) -> str:
    """``object 3072, joints 12`` (most first), or ``none simulated``."""
    return ", ".join(f"{rule} {n}" for rule, n in ranked_deaths(deaths).items()) or "none simulated"


def reads_before(frame: int, changed: int, direction: int, horizon: int) -> bool:
    """Whether what a search knows at ``frame`` (a window boundary, or a window's end) was made
    from targets strictly before ``changed`` in the direction of travel: the windows that led
    there read up to ``horizon`` frames ahead of where they started, plus one frame for the
    velocity differences."""
    return (changed - (frame + direction * (horizon + 1))) * direction > 0


def rewind(state: SearchState, changed: int, horizon: int) -> None:
    """Cut ``state`` back to its last boundary whose elites were made from targets before frame
    ``changed`` (:func:`reads_before`), because the targets from there on were replaced.

    Nodes made after that point are dropped (so :func:`result_of` never returns a path through
    the old targets), the visit counts of the windows that read the changed frames are cleared,
    the backtracks are given back (the frames from there on are searched as new) and the search
    may run again. What is kept was chosen as it was, so a rewound search is deterministic for
    its history, not equal to a fresh search over the new targets: backtracks from the later
    frames may have chosen part of it. The start boundary is always kept: with nothing before
    ``changed`` it is the start state alone."""
    d = state.direction
    keep = [i for i, node in enumerate(state.nodes) if reads_before(node.frame, changed, d, horizon)]
    new_id = {old: new for new, old in enumerate(keep)}
    new_id.update({nid: nid for nid in state.stack[0].nodes})
    state.nodes = [dataclasses.replace(state.nodes[i], parent=new_id[state.nodes[i].parent]) for i in keep]
    stack = [state.stack[0]] + [b for b in state.stack[1:] if reads_before(b.frame, changed, d, horizon)]
    state.stack = [Boundary(b.frame, [new_id[n] for n in b.nodes]) for b in stack]
    state.visits = {f: v for f, v in state.visits.items() if reads_before(f, changed, d, horizon)}
    state.backtracks = 0
    state.stopped = ""
    state.failed_by = ()
    state.stall_frame, state.stall_deaths = -1, {}


def farthest_node(state: SearchState) -> int:
    """The node whose trajectory reaches farthest from the start: the current boundary's best elite
    when no committed window went farther, else, among the nodes at the farthest frame (reached
    before a backtrack), the one whose trajectory has the lowest total cost."""
    top = state.stack[-1].nodes[0]
    if not state.nodes:
        return top
    depth = [abs(node.frame - state.start_frame) for node in state.nodes]
    far = max(depth)
    if not is_start(top) and depth[top] == far:
        return top
    best, best_cost = top, np.inf
    for i in (i for i, d in enumerate(depth) if d == far):
        cost, nid = 0.0, i
        while not is_start(nid):
            cost += float(state.nodes[nid].step_cost.sum())
            nid = state.nodes[nid].parent
        if cost < best_cost:
            best, best_cost = i, cost
    return best


def result_of(state: SearchState) -> TrackResult:
    """The trajectory of :func:`farthest_node`, from the start to the farthest frame the search
    reached (every window of it was committed, so every S.6 rule held on it: a later backtrack only
    means the search found no way on from there)."""
    chain: list[Node] = []
    nid = farthest_node(state)
    while not is_start(nid):
        chain.append(state.nodes[nid])
        nid = chain[-1].parent
    chain.reverse()
    start = state.start_of(nid)
    s_dim = start.shape[0]
    steps = sum(node.targets.shape[0] for node in chain)
    frames = state.start_frame + state.direction * np.arange(steps + 1)
    return TrackResult(
        direction=state.direction,
        frames=frames,
        states=np.concatenate([start[None]] + [n.states for n in chain]) if chain else start[None].copy(),
        targets=np.concatenate([n.targets for n in chain]) if chain else np.zeros((0, 153)),
        hand_contact=np.concatenate([np.zeros((1, 2), dtype=bool)] + [n.hand_contact for n in chain]),
        step_cost=np.concatenate([np.zeros(1)] + [n.step_cost for n in chain]),
        finished=state.stopped == END,
        stopped=state.stopped,
        seed=state.seed,
        control_steps=state.control_steps,
        physics_steps=state.physics_steps,
        seconds=state.seconds,
        backtracks=state.backtracks,
        stall_frame=state.stall_frame,
        stall_deaths=dict(state.stall_deaths),
        state_dim=s_dim,
    )
