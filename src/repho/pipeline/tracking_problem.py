"""The real training problem of one input sequence: scene, simulator envs (``cfg.sim.backend``), reference, outputs.

``build_problem(input, fmt, cfg)`` loads the sequence, builds its scene (``cfg.scene``) and its
:class:`repho.task.reference.Reference` (``cfg.task``) once, and gives :class:`TrainingProblem`
factories for training envs and for a 1-env evaluation env without the time limit. The frame-0
rollout of the evaluation becomes the run result files (docs/architecture.md, run result files):
simulated frames up to the first S.6 failure, the kinematic input (fallback) after it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from repho.assets.scene import Scene, build_scene
from repho.data.loaders.registry import LoadOptions, load_sequence
from repho.data.sequence import HOISequence
from repho.pipeline.inputs import for_simulation
from repho.pipeline.run_result import write_run_result
from repho.pipeline.problem import TrainingProblem
from repho.presets import RunConfig
from repho.recovery.result import merge_fallback
from repho.rl.evaluate import TrackResult
from repho.rl.protocols import StepOutLike
from repho.sim.factory import make_backend
from repho.sim.state import StateLayout, sequence_from_states
from repho.task.env import TrackingEnv
from repho.task.reference import build_reference


def build_problem(input_path: Path, fmt: str | None, cfg: RunConfig) -> TrainingProblem:
    """Load ``input_path`` and build everything the training of one policy needs."""
    seq, _ = for_simulation(load_sequence(Path(input_path), fmt, LoadOptions()).sequence, cfg.scene.timestep,
                            cfg.sim.substeps, cfg.input)
    scene = build_scene(seq, cfg.scene)
    reference = build_reference(seq, scene, cfg.task, cfg.rl.device)
    num_frames = reference.num_frames
    # the evaluation rolls out the whole sequence: no time limit (Table S.3's 300 is for training)
    eval_task = dataclasses.replace(
        cfg.task, termination=dataclasses.replace(cfg.task.termination, max_episode_length=num_frames + 1)
    )

    def make_env(num_envs: int) -> TrackingEnv:
        return TrackingEnv(make_backend(scene, num_envs, cfg.sim), reference, cfg.task)

    def make_eval_env() -> TrackingEnv:
        return TrackingEnv(make_backend(scene, 1, cfg.sim), reference, eval_task)

    return TrainingProblem(
        make_env=make_env,
        make_eval_env=make_eval_env,
        reference_states=lambda direction: reference.kinematic_states(np.arange(num_frames), direction),
        num_frames=num_frames,
        output=lambda: SequenceOutput(seq, scene, num_frames),
    )


class SequenceOutput:
    """Records env 0 of the frame-0 rollout and writes it as the run result files."""

    def __init__(self, seq: HOISequence, scene: Scene, num_frames: int) -> None:
        self.seq, self.layout, self.num_frames = seq, StateLayout.from_scene(scene), num_frames
        self.frames: list[int] = []
        self.states: list[np.ndarray] = []
        self.hand_contact: list[np.ndarray] = []

    def record(self, out: StepOutLike) -> None:
        """Keep env 0's reached frame, state and simulated hand contact of one step."""
        self.frames.append(int(torch.as_tensor(out.info["frame"])[0]))
        self.states.append(np.asarray(out.info["state"][0], dtype=np.float64).copy())
        self.hand_contact.append(torch.as_tensor(out.info["hand_contact"])[0].cpu().numpy().astype(bool))

    def write(self, root: Path, tracked: TrackResult, start_state: np.ndarray) -> None:
        """result.npz / result_frames.npz / input.npz: frames before the failure simulated (frame 0 =
        the start state, its hand contact unknown = False), the kinematic input from the failure on."""
        t = self.num_frames
        states = np.repeat(np.asarray(start_state, dtype=np.float64)[None], t, axis=0)
        simulated = np.zeros(t, dtype=bool)
        hand = np.zeros((t, 2), dtype=bool)
        simulated[tracked.start_frame] = True
        for frame, state, contact in list(zip(self.frames, self.states, self.hand_contact))[: tracked.frames_tracked]:
            states[frame], simulated[frame], hand[frame] = state, True, contact
        output = merge_fallback(sequence_from_states(self.layout, states, self.seq), self.seq, simulated)
        write_run_result(root, output, self.seq, simulated, hand)
