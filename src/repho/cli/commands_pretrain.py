"""``repho pretrain``: a policy cloned from ``repho track`` runs (pi_pre for ``--init``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import typer

from repho.cli.output import emit
from repho.presets import PRESETS, parse_overrides, resolve

SET_HELP = ("Override one config value, KEY=VALUE with a dotted key (use the values `repho train` will get, "
            "e.g. task.action.fingers=reference); repeatable.")


def register(app: typer.Typer) -> None:
    """Add ``pretrain`` to the app."""

    @app.command("pretrain")
    def pretrain_cmd(
        track_runs: list[Path] = typer.Argument(..., metavar="TRACK_RUN...", help="`repho track` run folders (one direction)."),
        out: Path = typer.Option(..., "--out", help="Run folder to create."),
        preset: str = typer.Option("cpu", "--preset", help=f"One of {', '.join(PRESETS)} (the preset the runs were tracked with and `repho train` will use)."),
        epochs: int = typer.Option(None, "--epochs", min=0, help="Cloning passes over the pairs (default: the preset's bc.epochs)."),
        seed: int = typer.Option(None, "--seed", help="Seed of the cloning: the network's init (rl.seed), the held-out split and the batches (bc.seed) (default: the preset's)."),
        dagger_rounds: int = typer.Option(0, "--dagger-rounds", min=0, help="DAgger rounds after cloning: roll the policy out, label its states with short searches (control.* config), clone again."),
        dagger_centred: bool = typer.Option(False, "--dagger-centred", help="Centre each DAgger label search on the policy's own action (a label corrects it) instead of on the reference's targets."),
        overrides: list[str] = typer.Option([], "--set", help=SET_HELP),
        as_json: bool = typer.Option(False, "--json", help="Print pretrain.json."),
    ) -> None:
        """Clone a PPO policy from the sampling tracker's demonstrations (for `repho train --init`)."""
        from repho.pipeline.pretrain import check_runs, load_track_run, pretrain
        from repho.pipeline.run_folder import create
        from repho.rl.config import BCConfig, DAggerConfig

        cfg = resolve(preset, parse_overrides(overrides))
        if seed is not None:
            cfg = dataclasses.replace(cfg, rl=dataclasses.replace(cfg.rl, seed=seed))
        bc = getattr(BCConfig, preset)()
        if epochs is not None:
            bc = dataclasses.replace(bc, epochs=epochs)
        if seed is not None:
            bc = dataclasses.replace(bc, seed=seed)
        runs = [load_track_run(path) for path in track_runs]
        check_runs(runs, cfg)  # a bad run fails before the folder is created
        folder = create(out, cfg, track_runs[0])
        dagger = dataclasses.replace(getattr(DAggerConfig, preset)(), centre_on_policy=dagger_centred)
        result = pretrain(runs, folder, cfg, bc, dagger_rounds, dagger)
        emit({"run": str(folder.root), **result}, as_json, [
            f"run: {folder.root}",
            f"pairs: {result['pairs']} ({result['pairs_held_out']} held out), "
            f"replays bit-exact: {sum(r['bit_exact'] for r in result['replays'])} of {len(result['replays'])}",
            f"held-out action RMSE: {_fmt(result['held_out_action_rmse_before_rad'])} -> "
            f"{_fmt(result['held_out_action_rmse_after_rad'])} rad",
            f"clipped actions: {100 * result['clipped_share']:.2f} %, beyond the PPO bound: "
            f"{100 * result['beyond_bounds_share']:.1f} %",
            *[f"DAgger round {r['round']}: {sum(x['pairs_labelled'] for x in r['runs'])} pairs labelled, "
              f"{r['pairs_after']} in all" for r in result["dagger_rounds"]],
            *[f"closed loop from frame {c['start_frame']}: {c['frames_tracked']} of {c['frames_available']} frames "
              f"(the demonstration: {c['demonstration_frames']}){' ' + ', '.join(c['causes']) if c['causes'] else ''}"
              for c in result["closed_loop"]],
            f"checkpoint: {result['checkpoint']}",
        ])


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.4f}"
