"""Beyond the paper: escape authority, sliding columns and stall recovery, each on and off.

Three episodes from the campaigns, run with the improved settings' safety layer off
(``safety.escape``, ``safety.slide`` and ``safety.recover`` off, absolute α smoothing: the
campaigns' ``qp-improved-unguarded``), without the stall recovery, and with all of it on: one where
a circling ball sweeps through the wrist (escape authority), one where the arm deadlocked on a
boundary (sliding columns), one where it rested in a constrained local minimum (stall
recovery). The figure shows ‖δ‖, the stall indicator and the recovery's ticks, the worst
clearance margin and the position error over time; the table comes from the runs' summaries.
"""

from __future__ import annotations

import json
from pathlib import Path

from softprio.runs import RunResult, run_episode, write_run
from softprio.runs.metrics import stall_mask
from softprio.scenario import load_scenario

#: (key, title, scenario, overrides): episodes 2 of whole-arm-moving (camera off), 17 and 49 of
#: static-placements-whole-arm, with their drawn obstacles written out ({position}: drawn here).
EPISODES = [
    (
        "escape",
        "ball circling through the wrist (whole-arm-moving, episode 2)",
        "paper-static-whole-arm",
        [
            "world.obstacles.ball.motion={type: circular, center: [0.616, -0.338, 0.305], radius: 0.126, "
            "rate: 0.968, normal: [1.777, 1.431, -0.490], phase: 2.446}",
            "control.duration=10",
        ],
    ),
    (
        "deadlock",
        "static ball on the tool path (static-placements-whole-arm, episode 17)",
        "paper-static-whole-arm",
        ["world.obstacles.ball.motion.position={position}", "control.duration=8"],
    ),
    (
        "recovery",
        "constrained local minimum (static-placements-whole-arm, episode 49)",
        "paper-static-whole-arm",
        ["world.obstacles.ball.motion.position={position}", "control.duration=8"],
    ),
]
#: The campaign episode whose drawn obstacle each {position} episode uses.
DRAWN = {"deadlock": 17, "recovery": 49}
#: The variants: the safety layer off (the campaigns' qp-improved-unguarded), then on without
#: the stall recovery, then all on (the scenario's defaults).
VARIANTS = {
    "safety layer off": [
        "safety.escape=false",
        "safety.slide=false",
        "safety.recover=false",
        "control.singular_damping=0.0",
        "tuner.smoothing_rule=absolute",
        "tuner.smoothing=0.1",
    ],
    "no stall recovery": ["safety.recover=false"],
    "all on": [],
}


def _drawn_position(episode: int) -> list[float]:
    from softprio.campaign.spec import episode_overrides, load_campaign

    _, overrides = episode_overrides(load_campaign("static-placements-whole-arm"), episode, "qp-improved")
    draw = next(o for o in overrides if o.startswith("world.obstacles.ball.motion.position="))
    return [round(x, 4) for x in json.loads(draw.split("=", 1)[1])]


def _plot(runs: dict[str, RunResult], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from softprio.runs.figures import save_figure

    fig, axes = plt.subplots(4, 1, figsize=(7.0, 7.2), sharex=True)
    for name, r in runs.items():
        a, t = r.arrays, r.arrays["t"]
        pos = [j for j, o in enumerate(r.meta["objectives"]) if o["type"] == "target_distance"]
        axes[0].plot(t, a["escape_norm"], label=name)
        line = axes[1].step(t, stall_mask(a, r.meta).astype(float), where="post", label=f"{name}: stalled")[0]
        if a["recovering"].any():
            axes[1].step(t, 0.5 * a["recovering"], where="post", ls=":", color=line.get_color(),
                         label=f"{name}: recovering (0.5)")  # fmt: skip
        axes[2].plot(t, a["margin_true"].min(axis=1) * 1000, label=name)
        axes[3].plot(t, a["objective_error"][:, pos].max(axis=1), label=name)
    axes[0].set_ylabel("‖δ‖ [rad/s²]")
    axes[1].set_ylabel("stalled / recovering")
    axes[2].set_ylabel("worst margin [mm]")
    axes[2].axhline(0.0, color="k", ls="--", lw=1)
    axes[3].set_ylabel("‖p − p*‖ [m]")
    axes[3].set_xlabel("t [s]")
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    save_figure(fig, path)


def _row(key: str, variant: str, r: RunResult) -> str:
    s = r.summary
    pos = max(o["final_error"] for o in s["objectives"].values() if o["type"] == "target_distance")
    ttc = "never" if s["time_to_converge_s"] is None else f"{s['time_to_converge_s']:.2f} s"
    qp = s["qp"]
    return (
        f"| {key} | {variant} | {s['min_margin_m'] * 1000:+.1f} mm | {pos * 1000:.1f} mm | {ttc} | "
        f"{qp['escape_ticks']} | {qp['max_escape_norm']:.2f} | {qp['relaxed_ticks']} | "
        f"{s['stall']['time_s']:.2f} s | {'yes' if s['stall']['at_end'] else 'no'} | "
        f"{s['recovery']['searches']} / {s['recovery']['reached']} |"
    )


def run_safety(out: Path, quick: bool = False) -> list[str]:
    """Run the episodes in every variant into ``out/safety``; the report's lines."""
    rows, figures = [], []
    for key, title, scenario, overrides in EPISODES:
        runs: dict[str, RunResult] = {}
        position = _drawn_position(DRAWN[key]) if key in DRAWN else None
        for variant, extra in VARIANTS.items():
            ov = [o.replace("{position}", str(position)) for o in overrides] + extra
            if quick:
                ov.append("control.duration=4")
            sc = load_scenario(scenario, ov)
            runs[variant] = run_episode(sc)
            folder = f"{key}-{variant.replace(', ', '-').replace(' ', '-')}"
            write_run(runs[variant], sc, out / "safety" / folder, figures=False)
            rows.append(_row(key, variant, runs[variant]))
        _plot(runs, out / "safety" / f"{key}.png", title)
        figures.append((key, title))
    lines = [
        "## Beyond the paper: escape authority, sliding columns and stall recovery",
        "",
        "`paper-static-whole-arm` (tool point and every collision mesh of the arm 0.1 m from the ball) with the "
        "improved settings' safety layer off (`safety.escape=false`, `safety.slide=false`, `safety.recover=false`, "
        "absolute α smoothing 0.1), without the stall recovery (`safety.recover=false`) and all on (relative "
        "smoothing: the scenario's defaults). "
        "Escape authority commands U α + δ, δ the least-inertia-norm joint correction that satisfies every row, on "
        "ticks where no α ∈ [0, 1] mixture can; sliding columns offer each goal task's column, and the objectives' "
        "steepest descent, projected onto the tangent cone of the active clearances (see `softprio.safety`); on a "
        "stall the recovery searches a posture that meets the goals with every constraint kept and drives to it in "
        "joint space, every row still enforced (`softprio.recovery`). Stalled: not converged and no position "
        "error fell by more than 2 mm over the last second. Recovery: searches / recoveries that reached their goal.",
        "",
        "| episode | variant | worst margin | final position error | converged at | escape ticks | max ‖δ‖ | "
        "relaxed ticks | time stalled | stalled at the end | recovery |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]
    for key, title in figures:
        lines += [f"**{title}**", "", f"![{key}](safety/{key}.png)", ""]
    lines += _campaign_table()
    return lines


def _campaign_table() -> list[str]:
    """The safety layer off and on per committed campaign (from ``campaigns/*/summary.json``, when present)."""
    root = Path(__file__).resolve().parents[3] / "campaigns"
    rows = []
    for path in sorted(root.glob("*/summary.json")):
        s = json.loads(path.read_text())
        methods = s.get("methods", {})
        if "qp-improved-unguarded" not in methods:
            continue
        cells = []
        for name in ("fixed", "qp-faithful", "qp-improved-unguarded", "qp-improved"):
            m = methods.get(name)
            if m is None:
                cells.append("—")
                continue
            rate, viol, worst = m.get("success_rate_reachable"), m["violation_rate"], m["worst_margin_m"]
            if rate is None or viol is None or worst is None:  # strict JSON: null where nothing completed
                cells.append("—")
                continue
            cells.append(f"{100 * rate:.0f} % / {100 * viol:.0f} % / {worst * 1000:+.1f} mm")
        rows.append(f"| `{s['campaign']}` ({s['episodes']}) | " + " | ".join(cells) + " |")
    if not rows:
        return []
    return [
        "Campaigns (`softprio campaign NAME`; committed results in `campaigns/`): success among reachable scenes / "
        "episodes with a violation beyond 1 mm / worst margin.",
        "",
        "| campaign (episodes) | fixed | QP, paper's settings | QP improved, safety layer off | QP improved |",
        "|---|---|---|---|---|",
        *rows,
        "",
    ]
