"""Run every experiment of the paper (Sec. III), draw its figures, measure Table I, and write
``report.md`` saying claim by claim what reproduced, with the numbers."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from softprio.bench.common import machine
from softprio.bench.table1 import measure as measure_table1
from softprio.bench.table1 import table as table1_table
from softprio.fileio import atomic_write_text
from softprio.learning import LearningBudget, learn, save_learning
from softprio.runs import RunResult, run_episode, write_run
from softprio.runs.figures import objectives_ylim, plot_alpha, plot_comparison, plot_objectives
from softprio.scenario import load_scenario
from softprio.view import write_replay

#: Tolerances of the verdicts [m]: a constraint "holds" with margin ≥ −1 mm.
HOLD_TOLERANCE = 1e-3
TRACKING_TOLERANCE = 0.02


@dataclass(frozen=True)
class Experiment:
    """One run of the report: a scene, a method, the paper's settings or softprio's."""

    key: str
    scene: str
    scenario: str
    method: str
    variant: str
    quick_duration: float

    @property
    def label(self) -> str:
        """Legend label."""
        return f"{self.method} ({self.variant})"


EXPERIMENTS = [
    Experiment("static-qp", "static", "paper-static", "qp", "faithful", 5.0),
    Experiment("static-fixed", "static", "paper-static", "fixed", "faithful", 5.0),
    Experiment("static-bo", "static", "paper-static", "bo", "faithful", 3.0),
    Experiment("static-improved-qp", "static", "paper-static-improved", "qp", "improved", 5.0),
    Experiment("static-learned", "static", "paper-static", "learned", "faithful", 5.0),
    Experiment("dynamic-obstacle-qp", "dynamic-obstacle", "paper-dynamic-obstacle", "qp", "faithful", 8.0),
    Experiment("dynamic-obstacle-fixed", "dynamic-obstacle", "paper-dynamic-obstacle", "fixed", "faithful", 8.0),
    Experiment(
        "dynamic-obstacle-improved-qp", "dynamic-obstacle", "paper-dynamic-obstacle-improved", "qp", "improved", 8.0
    ),
    Experiment("dynamic-obstacle-learned", "dynamic-obstacle", "paper-dynamic-obstacle", "learned", "faithful", 8.0),
    Experiment("dynamic-target-qp", "dynamic-target", "paper-dynamic-target", "qp", "faithful", 5.0),
    Experiment("dynamic-target-fixed", "dynamic-target", "paper-dynamic-target", "fixed", "faithful", 5.0),
    Experiment("dynamic-target-improved-qp", "dynamic-target", "paper-dynamic-target-improved", "qp", "improved", 5.0),
    Experiment("dynamic-target-learned", "dynamic-target", "paper-dynamic-target", "learned", "faithful", 5.0),
]
#: CMA-ES budget of the transfer study, quick and full (the full one solves paper-static).
LEARNING_BUDGET = {True: LearningBudget(basis=4, population=6, generations=4), False: LearningBudget()}
SCENES = {
    "static": "Static obstacle (Sec. III-A, B, C; Figs. 3-8)",
    "dynamic-obstacle": "Randomly moving obstacle (Sec. III-D-1; Figs. 9-11)",
    "dynamic-target": "Randomly moving target (Sec. III-D-2; Figs. 12-13)",
}


def _run(exp: Experiment, quick: bool, weights: Path) -> tuple[RunResult, object]:
    overrides = [f"tuner.method={exp.method}"]
    if exp.method == "learned":
        overrides.append(f"tuner.weights_file={weights}")
    if quick:
        overrides.append(f"control.duration={exp.quick_duration}")
    scenario = load_scenario(exp.scenario, overrides)
    return run_episode(scenario), scenario


def _mm(x: float | None) -> str:
    return "—" if x is None else f"{x * 1000:+.1f} mm"


def _seconds(x: float | None) -> str:
    return "never" if x is None else f"{x:.2f} s"


def _step_ms(median_us: float) -> str:
    return "— (no tuning)" if median_us != median_us else f"{median_us / 1000:.3f} ms"  # NaN: fixed weights


def _violation_s(summary: dict) -> float:
    return sum(c["time_in_violation_s"] for c in summary["constraints"].values())


def _claims(s: dict[str, dict], table1: list[dict]) -> list[tuple[str, str, bool, str]]:
    """(paper's claim, settings, reproduced?, evidence) computed from the summaries."""

    def pos(key: str) -> dict:
        return next(o for o in s[key]["objectives"].values() if o["type"] == "target_distance")

    def align(key: str) -> dict:
        return next(o for o in s[key]["objectives"].values() if o["type"] == "axis_alignment")

    out = []
    for key, variant in (("static-qp", "faithful"), ("static-improved-qp", "improved")):
        r = s[key]
        ok = r["min_margin_m"] >= -HOLD_TOLERANCE and r["time_to_converge_s"] is not None
        out.append((
            "QP tuning keeps the constraint within its bound and its objectives go to zero (Fig. 6)", variant, ok,
            f"min clearance margin {_mm(r['min_margin_m'])}; final ‖p − p*‖ {pos(key)['final_error'] * 1000:.1f} mm, "
            f"g_o2 + 1 = {align(key)['final_error']:.3f}; converged at {_seconds(r['time_to_converge_s'])}",
        ))  # fmt: skip
    b, q = s["static-bo"], s["static-qp"]
    chatter = b["alpha"]["total_variation"] / max(b["qp"]["bo_steps"], 1)
    breaks_little = -0.03 <= b["min_margin_m"] < -1e-4
    nearly = pos("static-bo")["final_error"] < 0.05 and align("static-bo")["final_error"] < 0.1
    out.append((
        "BO tuning breaks the bound a little, its objectives nearly reach zero, its weights chatter (Figs. 5, 8)",
        "faithful", breaks_little and nearly and chatter > 0.1,
        f"min margin {_mm(b['min_margin_m'])} (a little: between −30 and −0.1 mm: {breaks_little}); final "
        f"‖p − p*‖ {pos('static-bo')['final_error'] * 1000:.1f} mm, g_o2 + 1 = {align('static-bo')['final_error']:.3f} "
        f"(nearly zero: {nearly}); mean |Δα| summed over tasks per BO step {chatter:.2f} "
        f"(QP per tick: {q['alpha']['total_variation'] / max(q['ticks'], 1):.3f})",
    ))  # fmt: skip
    f = s["static-fixed"]
    out.append((
        "Fixed weights break the bound and the objectives do not converge (Figs. 4, 7)", "faithful",
        f["min_margin_m"] < -HOLD_TOLERANCE and f["time_to_converge_s"] is None,
        f"min margin {_mm(f['min_margin_m'])}; final ‖p − p*‖ {pos('static-fixed')['final_error'] * 1000:.0f} mm",
    ))  # fmt: skip
    for key, variant in (("dynamic-obstacle-qp", "faithful"), ("dynamic-obstacle-improved-qp", "improved")):
        r, fx = s[key], s["dynamic-obstacle-fixed"]
        out.append((
            "QP tuning avoids the randomly moving obstacle while fixed weights do not (Figs. 10, 11)", variant,
            r["min_margin_m"] >= -HOLD_TOLERANCE and fx["min_margin_m"] < -HOLD_TOLERANCE,
            f"joint-4 clearance margin: qp {_mm(r['min_margin_m'])} ({_violation_s(r):.2f} s in violation), "
            f"fixed {_mm(fx['min_margin_m'])} ({_violation_s(fx):.2f} s)",
        ))  # fmt: skip
    for key, variant in (("dynamic-target-qp", "faithful"), ("dynamic-target-improved-qp", "improved")):
        r = s[key]
        tracking = pos(key)["mean_error_last_half"]
        out.append((
            "QP tuning tracks the randomly moving target within the bound (Figs. 12, 13)", variant,
            r["min_margin_m"] >= -HOLD_TOLERANCE and tracking <= TRACKING_TOLERANCE,
            f"min margin {_mm(r['min_margin_m'])}; mean ‖p − p*‖ over the second half {tracking * 1000:.1f} mm "
            f"(tolerance {TRACKING_TOLERANCE * 1000:.0f} mm); fixed weights: "
            f"{_mm(s['dynamic-target-fixed']['min_margin_m'])}",
        ))  # fmt: skip
    st, do, dt_ = s["static-learned"], s["dynamic-obstacle-learned"], s["dynamic-target-learned"]
    solves_static = st["min_margin_m"] >= -HOLD_TOLERANCE and st["time_to_converge_s"] is not None
    fails_dynamic = (
        do["min_margin_m"] < -HOLD_TOLERANCE
        or dt_["min_margin_m"] < -HOLD_TOLERANCE
        or pos("dynamic-target-learned")["mean_error_last_half"] > TRACKING_TOLERANCE
    )
    out.append((
        "Weights learned offline (CMA-ES) solve the static scene but not scenes that change at random (Sec. I)",
        "faithful", solves_static and fails_dynamic,
        f"learned on paper-static: margin {_mm(st['min_margin_m'])}, final ‖p − p*‖ "
        f"{pos('static-learned')['final_error'] * 1000:.0f} mm, converged {_seconds(st['time_to_converge_s'])} "
        f"(solves it: {solves_static}); replayed on the moving obstacle: margin {_mm(do['min_margin_m'])}; on the "
        f"moving target: margin {_mm(dt_['min_margin_m'])}, mean tracking error "
        f"{pos('dynamic-target-learned')['mean_error_last_half'] * 1000:.0f} mm (fails there: {fails_dynamic})",
    ))  # fmt: skip
    ratios = [r["ratio"] for r in table1]
    ours = ", ".join(f"{r['weights']}: {r['ratio']:.0f}×" for r in table1)
    paper = ", ".join(f"{r['paper_ratio']:.0f}×" for r in table1)
    out.append((
        "QP tuning is orders of magnitude faster than BO tuning (Table I)", "faithful", min(ratios) >= 100,
        f"BO / QP median time per tuning step, by number of weights: {ours} (paper: {paper})",
    ))  # fmt: skip
    return out


def _metrics_table(rows: list[tuple[Experiment, dict]]) -> str:
    head = (
        "| run | settings | min margin | time in violation | final ‖p − p*‖ | final g_o2 + 1 | converged at | "
        "α max step | α total variation | relaxed ticks | tick median | tuning step median |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for exp, s in rows:
        pos = next((o for o in s["objectives"].values() if o["type"] == "target_distance"), None)
        ali = next((o for o in s["objectives"].values() if o["type"] == "axis_alignment"), None)
        viol = _violation_s(s)
        ttc = s["time_to_converge_s"]
        lines.append(
            f"| {exp.method} | {exp.variant} (`{exp.scenario}`) | {_mm(s['min_margin_m'])} | {viol:.2f} s | "
            f"{pos['final_error'] * 1000:.1f} mm | {ali['final_error']:.3f} | {_seconds(ttc).replace('never', '—')} | "
            f"{s['alpha']['max_step']:.2f} | {s['alpha']['total_variation']:.1f} | {s['qp']['relaxed_ticks']} | "
            f"{s['timing_us']['tick']['median']:.0f} µs | {_step_ms(s['timing_us']['solve']['median'])} |"
        )
    return head + "\n".join(lines) + "\n"


def reproduce(out: Path, quick: bool = False, progress: bool = True) -> Path:
    """Run everything into ``out`` and return the path of ``report.md``."""
    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, tuple[Experiment, RunResult]] = {}
    budget = LEARNING_BUDGET[quick]
    learn_on = load_scenario(
        "paper-static",
        ["tuner.method=fixed"] + ([f"control.duration={EXPERIMENTS[0].quick_duration}"] if quick else []),
    )
    b = budget  # the full budget's 2400 episodes on two worker processes (same result as serial)
    learned = learn(learn_on, b.parameterisation, b.basis, b.population, b.generations, b.seed, progress,
                    0 if quick else 2, b.restarts)  # fmt: skip
    weights = save_learning(learned, learn_on, out / "learned")
    for exp in tqdm(EXPERIMENTS, desc="experiments", disable=not progress, leave=False):
        result, scenario = _run(exp, quick, weights)
        write_run(result, scenario, out / "runs" / exp.key, figures=False)
        write_replay(out / "runs" / exp.key)
        results[exp.key] = (exp, result)
    figures: dict[str, list[str]] = {}
    for scene in SCENES:
        group = [(e, r) for e, r in results.values() if e.scene == scene]
        ylim = objectives_ylim([(r.arrays, r.meta) for _, r in group])
        names = []
        for exp, r in group:
            folder = out / "runs" / exp.key
            plot_alpha(r.arrays, r.meta, folder / "alpha.png")
            plot_objectives(r.arrays, r.meta, folder / "objectives.png", ylim)
            names += [f"runs/{exp.key}/alpha.png", f"runs/{exp.key}/objectives.png"]
        plot_comparison([(e.label, r.arrays, r.meta) for e, r in group], out / f"compare-{scene}.png", SCENES[scene])
        figures[scene] = [f"compare-{scene}.png", *names]
    table1 = measure_table1(3 if quick else 20)
    summaries = {k: r.summary for k, (_, r) in results.items()}
    claims = _claims(summaries, table1)
    m = machine()
    lines = [
        "# Reproduction of *Real-time tuning soft task priorities with quadratic programming*",
        "",
        f"Generated by `softprio reproduce{' --quick' if quick else ''}` on {m['cpu']} ({m['cores']} cores), "
        f"Python {m['python']}, {time.strftime('%Y-%m-%d %H:%M %Z')}, in {time.perf_counter() - start:.0f} s."
        + (" **Quick mode: shortened horizons; verdicts are indicative only.**" if quick else ""),
        "",
        "Every number below is computed from the runs in `runs/` (each with `summary.json`, `run.npz` and the "
        "resolved `scenario.yaml`). *faithful* = the paper's method as printed (adaptive Q, ‖e‖ objective, no "
        "smoothing, the camera's last sample); *improved* = softprio's named settings on the same scene.",
        "",
        "## Claims",
        "",
        "| paper's claim | settings | verdict | evidence |",
        "|---|---|---|---|",
    ]
    for claim, variant, ok, evidence in claims:
        lines.append(f"| {claim} | {variant} | {'reproduced' if ok else '**not reproduced**'} | {evidence} |")
    lines += ["", f"A constraint counts as kept with a true margin ≥ {-HOLD_TOLERANCE * 1000:.0f} mm.", ""]
    for scene, title in SCENES.items():
        rows = [(e, r.summary) for e, r in results.values() if e.scene == scene]
        lines += [f"## {title}", "", _metrics_table(rows)]
        lines += [f"![comparison]({figures[scene][0]})", ""]
        for exp, _ in [(e, r) for e, r in results.values() if e.scene == scene]:
            lines += [
                f"**{exp.label}** (`{exp.scenario}`, method `{exp.method}`; "
                f"[3-D replay](runs/{exp.key}/view.html))", "",
                f"![alpha](runs/{exp.key}/alpha.png) ![objectives](runs/{exp.key}/objectives.png)", "",
            ]  # fmt: skip
    lines += ["## Table I", "", table1_table(table1).markdown(), ""]
    lines += [
        "## Faithful and improved, side by side",
        "",
        "- The paper's adaptive Q (Q_ii = 0.5·|c_i| + 1e-10) makes α bang-bang; a smoothing term on α − α_prev "
        "(`tuner.smoothing`) and a half-squared position objective (`form: half_squared`) remove most of the "
        "switching and let the orientation objective converge; a joint damping task lets the acceleration-level "
        "mixture brake.",
        "- With a 30 Hz, 2 mm, 30 ms camera the constraint is only as good as the estimate: the improved runs fit a "
        "line through the last samples (`sensor.estimator: linear_fit`) and keep a small extra distance "
        "(`constraints.*.inflation`), reported against the paper's safety distance.",
        "- The paper constrains one point per obstacle; other links can still pass through the sphere "
        "(see the README).",
        "",
        "## Offline-learned weights (transfer study)",
        "",
        f"CMA-ES (`cma`, population {budget.population}, {budget.generations} generations, {budget.restarts} "
        f"restarts: {budget.episodes} episodes; {budget.basis} RBF weights per task, seed {budget.seed}) "
        f"learned α(t) on `paper-static` (best fitness {learned.fitness:.4g}; fitness = mean weighted objective "
        "error over the episode + 1000 × deepest violation [m]); the runs `learned` replay them on every scene. "
        "On the moving-obstacle scene task 3 is the joint-4 repulsion, so the third learned weight drives it: "
        "weights are transferred by task order.",
        "",
        "![learning curve](learned/learning_curve.png)",
        "",
    ]
    from softprio.reproduce.beyond import run_beyond

    lines += run_beyond(out, quick, progress)
    from softprio.reproduce.safety import run_safety

    lines += run_safety(out, quick)
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines))
    return report
