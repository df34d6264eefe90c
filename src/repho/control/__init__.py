"""The sampling tracker: controls searched in the simulator (SAMCON / MuJoCo MPC style).

Between ``task`` (reference, rewards, S.6 rules) and ``recovery``: it uses :mod:`repho.sim` to
simulate candidates and :mod:`repho.task` for the reference and the failure rules, and copies
neither. Modules, in the order the data flows:

- :mod:`repho.control.config` — :class:`TrackerConfig` (search sizes, offsets, cost weights);
- :mod:`repho.control.offsets` — PD-target offsets per joint group, piecewise linear in time;
- :mod:`repho.control.hand_space` — offsets along the hands' task space where they hold the object;
- :mod:`repho.control.load`, :mod:`repho.control.grip` — feed-forwards for a held object's load and a grip;
- :mod:`repho.control.cost` — the per-step tracking cost (pure torch functions);
- :mod:`repho.control.candidates` — one batch of candidates simulated from elite states;
- :mod:`repho.control.search` — windows, refinement rounds, elites, retries, backtracking;
- :mod:`repho.control.result` — what a search returns, and its open-loop replay;
- :mod:`repho.control.start_state` — a start state made physically valid.
"""
