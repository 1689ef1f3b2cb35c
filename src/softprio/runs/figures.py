"""Figures in the style of the paper's Fig. 3 (task priorities) and Fig. 6 (objectives and
constraint against the safety bound). Headless (Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from softprio.runs.recorder import atomic_write_bytes


def _save(fig: plt.Figure, path: Path) -> None:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def plot_alpha(arrays: dict[str, np.ndarray], meta: dict, path: Path) -> None:
    """α_i(t) of every task, on [−0.05, 1.05]."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for i, name in enumerate(meta["tasks"]):
        ax.plot(arrays["t"], arrays["alpha"][:, i], label=name, lw=1.2)
    ax.set(
        xlabel="time [s]",
        ylabel="task priority α",
        ylim=(-0.05, 1.05),
        title=f"{meta['scenario']} — {meta['method']}: task priorities",
    )
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)


def plot_objectives(arrays: dict[str, np.ndarray], meta: dict, path: Path) -> None:
    """Objective errors and each clearance distance against its safety bound."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    t = arrays["t"]
    for j, o in enumerate(meta["objectives"]):
        label = f"{o['name']} (g+1)" if o["type"] == "axis_alignment" else f"{o['name']} [m]"
        ax.plot(t, arrays["objective_error"][:, j], label=label, lw=1.2)
    for j, c in enumerate(meta["constraints"]):
        if c["type"] == "clearance":
            safety = -c["bound"]
            ax.plot(t, safety + arrays["margin_true"][:, j], label=f"{c['name']} distance [m]", lw=1.4)
            ax.axhline(safety, color="k", ls="--", lw=1, label=f"safety distance {safety:.3f} m")
    ax.set(
        xlabel="time [s]", ylabel="value", title=f"{meta['scenario']} — {meta['method']}: objectives and constraints"
    )
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
