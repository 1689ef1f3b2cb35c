"""One side-by-side table per campaign, from the campaign folders' ``summary.json`` files."""

from __future__ import annotations

import json
from pathlib import Path

from softprio.fileio import atomic_write_text

#: Column order of the methods every campaign may compare (others follow, in the spec's order).
CORE = ["fixed", "qp-faithful", "qp-improved-unguarded", "qp-improved", "bo", "learned", "pink", "mink", "hqp"]


def _pct(x: float | None) -> str:
    return "—" if x is None or x != x else f"{100 * x:.0f} %"


def _ci(ci: list[float]) -> str:
    return f"{100 * ci[0]:.0f}-{100 * ci[1]:.0f} %"


def _mm(x: float | None) -> str:
    return "—" if x is None or x != x else f"{x * 1000:+.1f} mm"


def _mrad(x: float) -> str:
    """An excursion [rad] in mrad; below 1 mrad with one significant digit (rounding at a limit)."""
    return f"{x * 1000:.0f} mrad" if x >= 1e-3 else f"{x * 1000:.1g} mrad"


def campaign_table(folder: Path) -> list[str]:
    """The markdown lines of one campaign: a row per method (core methods first)."""
    summary = json.loads((folder / "summary.json").read_text())
    spec = json.loads((folder / "campaign.json").read_text())
    methods = summary["methods"]
    order = [m for m in CORE if m in methods] + [m for m in methods if m not in CORE]
    lines = [
        f"### `{summary['campaign']}` ([report]({folder.name}/report.md))",
        "",
        spec.get("description", "").strip(),
        "",
        "| method | success (95 % CI) | success, reachable goals | clearance violations > 1 mm (95 % CI) | "
        "worst / median margin | time to converge, median (95 % CI) | joint limits crossed | tick, median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in order:
        m = methods[name]
        ttc, ci = m["time_to_converge_median_s"], m["time_to_converge_ci95_s"]
        converge = "—" if ttc is None or ttc != ttc else f"{ttc:.2f} s ({ci[0]:.2f}-{ci[1]:.2f})"
        joints = m.get("joint_limits", {})
        crossed = (
            f"{joints['episodes_beyond']} episodes, up to {_mrad(joints['worst_excursion'])}"
            if joints.get("episodes_beyond")
            else "0"
        )
        lines.append(
            f"| {name} | {_pct(m['success_rate'])} ({_ci(m['success_ci95'])}) | "
            f"{_pct(m['success_rate_reachable'])} of {m['reachable']} | "
            f"{_pct(m['violation_rate'])} ({_ci(m['violation_ci95'])}) | "
            f"{_mm(m['worst_margin_m'])} / {_mm(m['median_margin_m'])} | {converge} | {crossed} | "
            f"{m['tick_median_us']:.0f} µs |"
        )
    for name in order:
        weights = folder / "learned" / name / "weights.json"
        if weights.is_file():
            t = json.loads(weights.read_text())["training_scene"]
            lines += [
                "",
                f"`{name}` on its own training scene: {'success' if t['success'] else 'failure'}, final position "
                f"error {t['final_position_m'] * 1000:.1f} mm, worst margin {_mm(t['min_margin_m'])}.",
            ]
    return [*lines, ""]


def matrix(folders: list[Path]) -> list[str]:
    """Campaigns × core methods; each cell success on reachable goals [95 % CI] / violations / worst margin."""
    summaries = {f: json.loads((f / "summary.json").read_text()) for f in folders}
    present = [m for m in CORE if any(m in s["methods"] for s in summaries.values())]
    if not present:  # folders of other methods only (campaigns/qp-prioritised): their own tables say it all
        return []
    lines = [
        "| campaign | " + " | ".join(present) + " |",
        "|---|" + "---|" * len(present),
    ]
    for folder, summary in summaries.items():
        if not any(name in summary["methods"] for name in present):
            continue  # a campaign of other methods (the camera's sensing) has only its own table below
        cells = []
        for name in present:
            m = summary["methods"].get(name)
            cells.append(
                "not run"
                if m is None
                else f"{_pct(m['success_rate_reachable'])} [{_ci(m['success_reachable_ci95'])[:-2]}] / "
                f"{_pct(m['violation_rate'])} / "
                f"{_mm(m['worst_margin_m'])}"
            )
        lines.append(f"| `{folder.name}` | " + " | ".join(cells) + " |")
    return [*lines, ""]


def write_overview(root: Path) -> Path:
    """Write ``root/overview.md``: every campaign folder under ``root`` that has a summary."""
    folders = sorted(p.parent for p in root.glob("*/summary.json"))
    if not folders:
        raise FileNotFoundError(f"no campaign summaries (*/summary.json) under {root}")
    lines = [
        "# Campaigns side by side",
        "",
        "Written by `softprio campaign --overview` from each folder's `summary.json` (success: no clearance "
        "violation beyond the campaign's bound and the goal reached at the end; 95 % Wilson intervals for "
        "rates, bootstrap intervals for medians; tick times from each campaign's own run).",
        "",
    ]
    grid = matrix(folders)
    if grid:
        lines += [
            "Each cell: success among the episodes whose goal is reachable [95 % CI] / episodes with a clearance "
            "violation beyond 1 mm / worst margin. "
            "*not run*: the method cannot map that scene (see the campaign's YAML) or was not afforded there.",
            "",
            *grid,
        ]
    for folder in folders:
        lines += campaign_table(folder)
    path = root / "overview.md"
    atomic_write_text(path, "\n".join(lines))
    return path
