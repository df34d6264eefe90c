"""Benchmark plots (matplotlib, Agg backend, PNG files written atomically).

- :func:`plot_method_bars`: per-method bars of SR-B / SR-F / coverage and of the main errors.
- :func:`plot_error_curves`: per-frame error curves of one clip, one line per method.
- :func:`plot_contact_timelines`: per hand, reference contact labels vs each method's contact.
- :func:`plot_learning_curves`: episode length and reward over wall minutes, one line per run / policy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from repho.utils.atomic import atomic_path

BAR_GROUPS = (
    ("success", (("sr_b", "SR-B %"), ("sr_f", "SR-F %"), ("coverage", "coverage %"))),
    ("errors", (("human_cd_cm", "CD human cm"), ("object_cd_cm", "CD object cm"), ("mpjpe_cm", "MPJPE cm"),
                ("penetration_mean_cm", "penetration cm"), ("foot_skating_cm", "skating cm"))),
)
"""Panels of the bar figure: (title, ((metric key, label), ...))."""

CURVE_KEYS = (("mpjpe_cm", "MPJPE (cm)"), ("object_cd_cm", "object Chamfer (cm)"),
              ("penetration_cm", "penetration (cm)"))
"""Per-frame curves drawn by :func:`plot_error_curves`."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    return path


def plot_method_bars(rows: dict[str, dict[str, float | None]], path: Path) -> Path:
    """Grouped bars, one colour per method (``rows``: method -> aggregate())."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(BAR_GROUPS), figsize=(12, 3.8), gridspec_kw={"width_ratios": [3, 5]})
    methods = list(rows)
    width = 0.8 / max(1, len(methods))
    for ax, (title, metrics) in zip(axes, BAR_GROUPS):
        x = np.arange(len(metrics))
        for i, method in enumerate(methods):
            values = [rows[method].get(k) for k, _ in metrics]
            ax.bar(x + i * width, [np.nan if v is None else v for v in values], width, label=method)
        ax.set_xticks(x + width * (len(methods) - 1) / 2, [label for _, label in metrics], fontsize=8)
        ax.set_title(title)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    path = _save(fig, path)
    plt.close(fig)
    return path


def plot_error_curves(curves: dict[str, dict[str, np.ndarray]], fps: float, title: str, path: Path) -> Path:
    """Per-frame curves (``curves``: method -> curve dict of ``SequenceEvaluation``); NaN gaps are
    failures. Curves no method has (e.g. the 3D errors without ground truth) are left out."""
    plt = _pyplot()
    keys = [(k, label) for k, label in CURVE_KEYS if any(k in c for c in curves.values())]
    fig, axes = plt.subplots(max(1, len(keys)), 1, figsize=(9, 2.4 * max(1, len(keys))), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for ax, (key, label) in zip(axes, keys):
        for method, c in curves.items():
            if key in c:
                ax.plot(np.arange(c[key].shape[0]) / fps, c[key], label=method, lw=1)
        ax.set_ylabel(label, fontsize=8)
        ax.legend(fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    path = _save(fig, path)
    plt.close(fig)
    return path


def plot_contact_timelines(curves: dict[str, dict[str, np.ndarray]], fps: float, title: str, path: Path) -> Path:
    """Per hand: the reference labels, then each method's hand contact, as filled timelines."""
    plt = _pyplot()
    methods = [m for m, c in curves.items() if "hand_contact" in c]
    fig, axes = plt.subplots(2, 1, figsize=(9, 1.0 + 0.45 * (len(methods) + 1) * 2), sharex=True)
    for hand, ax in enumerate(axes):
        labels = ["reference"] + methods
        first = curves[methods[0]] if methods else {}
        ref = first.get("label_contact", first.get("ref_contact"))
        rows = [ref] + [curves[m]["hand_contact"] for m in methods]
        for i, row in enumerate(rows):
            if row is None:
                continue
            on = np.asarray(row)[:, hand].astype(float)
            t = np.arange(on.size) / fps
            ax.fill_between(t, i, i + 0.8 * on, step="post", color="k" if i == 0 else f"C{i - 1}")
        ax.set_yticks(np.arange(len(labels)) + 0.4, labels, fontsize=8)
        ax.set_ylabel(("left", "right")[hand] + " hand", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    path = _save(fig, path)
    plt.close(fig)
    return path


def plot_learning_curves(runs: dict[str, dict], path: Path, smooth: int = 10) -> Path:
    """``runs``: label -> ``{tag: Curve}`` (:func:`repho.eval.curves.read_run_curves`). Two panels,
    mean episode length and mean reward against wall minutes; a running mean over ``smooth`` epochs
    (drawn solid) over the raw values (faint)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for ax, (tag, label) in zip(axes, (("episode/length", "mean episode length (frames)"),
                                        ("reward/mean", "mean reward per step"))):
        for i, (name, curves) in enumerate(runs.items()):
            for key, curve in curves.items():
                if not key.endswith(tag):
                    continue
                policy = key[: -len(tag)].rstrip("/")
                line = f"{name} {policy}".strip()
                colour = f"C{i}"
                style = "--" if policy == "backward" else "-"
                ax.plot(curve.minutes, curve.values, color=colour, alpha=0.2, lw=0.8)
                ax.plot(curve.minutes, _running_mean(curve.values, smooth), color=colour, ls=style, label=line)
        ax.set_xlabel("wall minutes")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def _running_mean(v: np.ndarray, k: int) -> np.ndarray:
    """Mean of the last ``k`` finite values at each index (the first ones average what exists)."""
    v = np.asarray(v, dtype=np.float64)
    out = np.full_like(v, np.nan)
    for i in range(v.size):
        window = v[max(0, i - k + 1): i + 1]
        finite = window[np.isfinite(window)]
        if finite.size:
            out[i] = finite.mean()
    return out
