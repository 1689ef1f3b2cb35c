"""Beyond the paper: torque control on MuJoCo physics and redundant robots with many tasks.

Each scene runs with the QP tuner and with fixed weights; the section of the report is
computed from the runs' summaries (nothing is typed in by hand).
"""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from softprio.runs import RunResult, run_episode, write_run
from softprio.runs.figures import plot_alpha, plot_objectives, plot_worst_margin_comparison
from softprio.scenario import load_scenario

#: (scenario, title, quick duration [s]).
SCENES = [
    ("ur5-static-torque", "UR5, paper's static scene at torque level on MuJoCo", 4.0),
    ("panda-static", "Panda, static obstacle", 4.0),
    ("panda-static-torque", "Panda, static obstacle, torque level on MuJoCo", 4.0),
    ("panda-moving-obstacle", "Panda, moving obstacle", 4.0),
    ("talos-static", "Talos upper body, two static obstacles", 4.0),
    ("talos-moving-obstacle", "Talos upper body, two moving obstacles and a moving goal", 4.0),
    ("ur5-cell", "UR5 cell: between two shelves, a sweeping cylinder, the table, self-collision", 4.0),
    ("ur5-cell-torque", "UR5 cell at torque level on MuJoCo", 2.0),
    ("panda-cell", "Panda cell: the hand horizontal between two shelves, a sweeping cylinder, self-collision", 4.0),
]
METHODS = ["qp", "fixed"]


def _mm(x: float | None) -> str:
    return "—" if x is None else f"{x * 1000:+.1f} mm"


def _row(scenario: str, method: str, r: RunResult) -> str:
    s = r.summary
    worst = max(o["final_error"] for o in s["objectives"].values() if o["type"] == "target_distance")
    physics = s.get("physics")
    mj = "—"
    if physics:
        mesh = min((d for d in physics["min_mesh_clearance_m"].values() if d is not None), default=None)
        mj = f"{_mm(physics['min_margin_m'])} / {physics['contact_ticks']} / {_mm(mesh)}"
    tau = f"{s['torque']['max_ratio_to_limit']:.2f}" if "torque" in s else "—"
    meta = r.meta
    return (
        f"| `{scenario}` | {method} | {len(meta['joints'])} | {len(meta['tasks'])} | {len(meta['constraints'])} | "
        f"{_mm(s['min_margin_m'])} | {mj} | {tau} | {worst * 1000:.1f} mm | {s['qp']['relaxed_ticks']} | "
        f"{s['implementation'].split(' ')[0]} {s['timing_us']['tick']['median']:.0f} µs |"
    )


def run_beyond(out: Path, quick: bool = False, progress: bool = True) -> list[str]:
    """Run every scene with every method into ``out/beyond``; the report's lines."""
    rows, figures = [], []
    for scenario, title, quick_duration in tqdm(SCENES, desc="beyond the paper", disable=not progress, leave=False):
        runs = []
        for method in METHODS:
            overrides = [f"tuner.method={method}"] + ([f"control.duration={quick_duration}"] if quick else [])
            sc = load_scenario(scenario, overrides)
            result = run_episode(sc)
            folder = out / "beyond" / f"{scenario}-{method}"
            write_run(result, sc, folder, figures=False)
            plot_alpha(result.arrays, result.meta, folder / "alpha.png")
            plot_objectives(result.arrays, result.meta, folder / "objectives.png")
            rows.append(_row(scenario, method, result))
            runs.append((method, result.arrays, result.meta))
        plot_worst_margin_comparison(runs, out / "beyond" / f"compare-{scenario}.png", title)
        figures.append((scenario, title))
    lines = [
        "## Beyond the paper: torque control on MuJoCo, Panda, a Talos humanoid and a UR5 cell",
        "",
        "Whole-robot clearance (every collision mesh of the arm, as well as the tool point) in every scene; "
        "`ur5-cell` and `panda-cell` add box shelves, a sweeping cylinder (kept 5 cm plus 1 s of its approach "
        "speed away), the table plane and self-collision pairs. "
        "`ur5-static-torque` commands τ = M(q) q̈* + h(q, q̇) by Pinocchio's RNEA on MuJoCo rigid-body physics "
        "(2 kHz, controller at 500 Hz, gravity, 0.5 N·m·s/rad joint damping, a 5 cm mocap obstacle the arm can "
        "hit); MuJoCo's columns are its own clearance measurement (worst margin / ticks with a robot-obstacle "
        "contact / closest approach of any collision mesh to the obstacle); `panda-static-torque` is the same on the "
        "Panda (URDF damping 0.003 N·m·s/rad). The margin is b − g over all "
        "clearance constraints; the position error is the worst over the hands.",
        "",
        "| scene | method | DoF | tasks | clearance rows | worst margin | MuJoCo: margin / contact ticks / "
        "mesh distance | max τ / τ_max | final position error | relaxed ticks | tick median |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]
    for scenario, title in figures:
        lines += [f"**{title}** (`{scenario}`)", "", f"![{scenario}](beyond/compare-{scenario}.png)", ""]
    return lines
