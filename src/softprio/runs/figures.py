"""Figures in the style of the paper's Fig. 3 (task priorities) and Fig. 6 (objectives and
constraint against the safety bound). Headless (Agg backend)."""

from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from softprio.fileio import atomic_write_bytes
from softprio.objectives.base import CLEARANCE_KINDS

#: Clearance rows drawn one line each; beyond, one line per kind, obstacle and safety distance.
ROWS_DRAWN = 4


def save_figure(fig: plt.Figure, path: Path) -> None:
    """Write ``fig`` to ``path`` as a PNG (110 dpi), atomically, and close it."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def plot_alpha(arrays: dict[str, np.ndarray], meta: dict, path: Path) -> None:
    """α_i(t) of every task, on [−0.05, 1.05]. With more than :data:`ROWS_DRAWN` × 2 weights
    (a humanoid's tasks and their sliding columns) the legend sits beside the axes and the
    sliding columns are dashed."""
    names = meta["tasks"]
    crowded = len(names) > 2 * ROWS_DRAWN
    fig, ax = plt.subplots(figsize=(10 if crowded else 7, 4.2 if crowded else 3.2))
    colours = plt.get_cmap("tab20").colors
    for i, name in enumerate(names):
        style = {"color": colours[i % len(colours)], "ls": "--" if "~" in name else "-"} if crowded else {}
        ax.plot(arrays["t"], arrays["alpha"][:, i], label=name, lw=1.2, **style)
    ax.set(
        xlabel="time [s]",
        ylabel="task priority α",
        ylim=(-0.05, 1.05),
        title=f"{meta['scenario']} — {meta['method']}: task priorities",
    )
    if crowded:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    else:
        ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def objectives_ylim(runs: list[tuple[dict[str, np.ndarray], dict]]) -> tuple[float, float]:
    """One y range for the objectives figures of several runs, so they compare at a glance."""
    top = 0.0
    for arrays, meta in runs:
        top = max(top, float(np.max(arrays["objective_error"], initial=0.0)))
        for j, c in enumerate(meta["constraints"]):
            if c["type"] in CLEARANCE_KINDS:
                top = max(top, float(np.max(-c["bound"] + arrays["margin_true"][:, j])))
    return (-0.02 * top, 1.05 * top)


def plot_objectives(
    arrays: dict[str, np.ndarray], meta: dict, path: Path, ylim: tuple[float, float] | None = None
) -> None:
    """Objective errors and each clearance distance against its safety bound. With more than
    :data:`ROWS_DRAWN` clearance rows (a whole robot's meshes), the rows of one kind, obstacle and
    safety distance are drawn as one line, their closest at each tick; the legend then sits
    beside the axes."""
    clearances = [(j, c) for j, c in enumerate(meta["constraints"]) if c["type"] in CLEARANCE_KINDS]
    grouped = len(clearances) > ROWS_DRAWN
    fig, ax = plt.subplots(figsize=(9.5 if grouped else 7, 3.6))
    t = arrays["t"]
    for j, o in enumerate(meta["objectives"]):
        label = f"{o['name']} (g+1)" if o["type"] in ("axis_alignment", "gaze_alignment") else f"{o['name']} [m]"
        ax.plot(t, arrays["objective_error"][:, j], label=label, lw=1.2)
    lines: dict[tuple, list[int]] = {}
    for j, c in clearances:
        key = (c["type"], c.get("obstacle"), -c["bound"]) if grouped else (c["name"], None, -c["bound"])
        lines.setdefault(key, []).append(j)
    bounds_drawn: set[float] = set()
    for (what, obstacle, safety), rows in lines.items():
        distance = safety + arrays["margin_true"][:, rows].min(axis=1)
        name = what
        if grouped:
            name = f"{what} {obstacle or 'pairs'}" + (f", closest of {len(rows)}" if len(rows) > 1 else "")
        ax.plot(t, distance, label=f"{name} distance [m]", lw=1.4)
        if safety not in bounds_drawn:
            bounds_drawn.add(safety)
            ax.axhline(safety, color="k", ls="--", lw=1, label=f"safety distance {safety:.3f} m")
    ax.set(
        xlabel="time [s]", ylabel="value", title=f"{meta['scenario']} — {meta['method']}: objectives and constraints"
    )
    if ylim is not None:
        ax.set_ylim(*ylim)
    if grouped:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    else:
        ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_comparison(runs: list[tuple[str, dict[str, np.ndarray], dict]], path: Path, title: str) -> None:
    """Clearance (first clearance constraint) and position error of several runs of one scene."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5.2), sharex=True)
    safety = None
    for label, arrays, meta in runs:
        t = arrays["t"]
        for j, c in enumerate(meta["constraints"]):
            if c["type"] in CLEARANCE_KINDS:
                safety = -c["bound"]
                top.plot(t, safety + arrays["margin_true"][:, j], label=label, lw=1.2)
                break
        for j, o in enumerate(meta["objectives"]):
            if o["type"] == "target_distance":
                bottom.plot(t, arrays["objective_error"][:, j], label=label, lw=1.2)
                break
    if safety is not None:
        top.axhline(safety, color="k", ls="--", lw=1, label=f"safety {safety:.3f} m")
    _finish_pair(fig, top, bottom, title, "clearance [m]", "position error [m]", path)


def plot_worst_margin_comparison(runs: list[tuple[str, dict[str, np.ndarray], dict]], path: Path, title: str) -> None:
    """Worst clearance margin over all constraints (b − g [m]; MuJoCo's, dots, where measured)
    and worst position error over all target-distance objectives of several runs of one scene."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5.2), sharex=True)
    for label, arrays, meta in runs:
        t = arrays["t"]
        clear = [j for j, c in enumerate(meta["constraints"]) if c["type"] in CLEARANCE_KINDS]
        if clear:
            (line,) = top.plot(t, arrays["margin_true"][:, clear].min(axis=1), label=label, lw=1.2)
            if "mujoco_margin" in arrays:  # the ticks MuJoCo measured (those that could hold the minimum)
                mj = arrays["mujoco_margin"][:, clear]
                at = np.isfinite(mj).any(axis=1)
                if at.any():
                    top.plot(t[at], np.nanmin(mj[at], axis=1), ls="none", marker=".", ms=3, color=line.get_color(),
                             label=f"{label}, MuJoCo")  # fmt: skip
        dist = [j for j, o in enumerate(meta["objectives"]) if o["type"] == "target_distance"]
        if dist:
            bottom.plot(t, arrays["objective_error"][:, dist].max(axis=1), label=label, lw=1.2)
    top.axhline(0.0, color="k", ls="--", lw=1, label="bound")
    _finish_pair(fig, top, bottom, title, "worst clearance margin [m]", "worst position error [m]", path)


def _finish_pair(fig: plt.Figure, top, bottom, title: str, top_label: str, bottom_label: str, path: Path) -> None:
    """Labels, grid and legends of a clearance-over-error comparison figure; saves it."""
    top.set(ylabel=top_label, title=title)
    bottom.set(xlabel="time [s]", ylabel=bottom_label)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def plot_learning_curve(curve: list[dict[str, float]], path: Path, title: str) -> None:
    """Best and mean fitness per CMA-ES generation (log scale)."""
    fig, ax = plt.subplots(figsize=(6, 3.4))
    g = [c["generation"] for c in curve]
    ax.plot(g, [c["best"] for c in curve], "o-", label="best of generation")
    ax.plot(g, [c["mean"] for c in curve], "s--", label="mean of generation", alpha=0.7)
    ax.plot(g, [c["best_so_far"] for c in curve], "k-", lw=1, label="best so far")
    for a, b in itertools.pairwise(curve):
        if b.get("restart", 0) != a.get("restart", 0):  # an IPOP restart (population doubled)
            ax.axvline(b["generation"] - 0.5, color="grey", ls=":", lw=1)
    ax.set(xlabel="generation (dotted: restart, population ×2)", ylabel="fitness (lower is better)", yscale="log",
           title=title)  # fmt: skip
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    save_figure(fig, path)


def plot_loop(arrays: dict[str, np.ndarray], meta: dict, path: Path) -> None:
    """A robot run's loop: each period's tick and tick + I/O time against the period, deadline
    misses and the safe stop marked (top); the velocity target sent and the measured speed of
    the joint that moved most (bottom)."""
    t, period = arrays["t"], meta["dt"]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    top.plot(t, arrays["loop_time"] * 1e3, lw=0.6, label="tick + I/O")
    top.plot(t, arrays["tick_time"] * 1e3, lw=0.6, label="tick")
    top.axhline(period * 1e3, color="k", ls="--", lw=0.8, label=f"period {period * 1e3:g} ms")
    miss = arrays["deadline_miss"].astype(bool)
    if miss.any():
        top.plot(t[miss], np.full(miss.sum(), period * 1e3), "rv", ms=4, label="deadline miss")
    stopping = arrays["phase"] == 2
    for ax in (top, bottom):
        if stopping.any():
            ax.axvspan(t[stopping][0], t[stopping][-1] + period, color="0.85", label="safe stop" if ax is top else None)
        ax.grid(alpha=0.3)
    top.set(ylabel="time [ms]", title=f"{meta['scenario']} on {meta['plant'].get('connection', 'a robot')}")
    top.legend(loc="upper right", fontsize=8, ncol=2)
    moved = np.abs(arrays["v"]).max(axis=0)
    j = int(np.argmax(moved)) if moved.size else 0
    name = meta["joints"][j] if j < len(meta["joints"]) else f"joint {j}"
    if meta["plant"].get("level_sent") == "velocity":
        bottom.plot(t, arrays["sent"][:, j], lw=1.0, label=f"{name}: velocity target sent")
    bottom.plot(t, arrays["v"][:, j], lw=1.0, label=f"{name}: measured")
    bottom.set(xlabel="time [s]", ylabel="joint speed [rad/s]")
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
