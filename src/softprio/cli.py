"""The ``softprio`` command line: list, show and run scenarios."""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
from pathlib import Path

from softprio.camera_commands import add_camera_commands
from softprio.errors import SoftprioError


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from softprio.scenario import builtin_names, load_scenario

    for name in builtin_names():
        print(f"{name:28s} {load_scenario(name).description}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from softprio.scenario import dump, load_scenario

    print(dump(load_scenario(args.scenario, args.set)), end="")
    return 0


def _headline(summary: dict) -> str:
    parts = [f"{summary['scenario']} [{summary['method']}, {summary['level']}]"]
    if summary["min_margin_m"] is not None:
        parts.append(f"min clearance margin {summary['min_margin_m'] * 1000:+.1f} mm")
    for name, o in summary["objectives"].items():
        parts.append(f"{name} final {o['final_error']:.4f}")
    ttc = summary["time_to_converge_s"]
    parts.append(f"converged at {ttc:.2f} s" if ttc is not None else "not converged")
    qp = summary["qp"]
    if qp["relaxed_ticks"] or qp["fallback_ticks"]:
        parts.append(f"relaxed {qp['relaxed_ticks']}, fallback {qp['fallback_ticks']} ticks")
    recovery = summary.get("recovery") or {}
    if recovery.get("searches"):
        parts.append(
            f"stall recovery: {recovery['searches']} searches, {recovery['reached']} reached, "
            f"{recovery['time_s']:.2f} s driven"
        )
    parts.append(f"tick median {summary['timing_us']['tick']['median']:.0f} µs")
    return "; ".join(parts)


def _cmd_run(args: argparse.Namespace) -> int:
    from softprio.runs import run_episode, write_run
    from softprio.scenario import load_scenario

    overrides = list(args.set)
    if args.weights is not None:
        overrides += ["tuner.method=learned", f"tuner.weights_file={args.weights}"]
    if args.method is not None:
        overrides.append(f"tuner.method={args.method}")
    if args.duration is not None:
        overrides.append(f"control.duration={args.duration}")
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    if args.robot is not None:
        if args.robot == "plant":
            overrides.append("connection.type=plant")
        else:
            from softprio.connection.base import parse_robot_address

            kind, host = parse_robot_address(args.robot)
            overrides += [f"connection.type={kind}", f"connection.host={host}"]
    if args.move_to_start:
        overrides.append("connection.move_to_start=true")
    if args.until_converged is not None:
        overrides.append(f"connection.until_converged={args.until_converged}")
    scenario = load_scenario(args.scenario, overrides)
    out = Path(args.out) if args.out else Path("runs") / safe_name(f"{scenario.name}-{scenario.tuner.method}")
    writable_folder(out)  # before the simulation, not after it
    if args.reachability is not None and not all(x > 0 for x in args.reachability):
        raise SoftprioError(f"--reachability needs two tolerances > 0 (m, alignment), got {args.reachability}")
    live = None
    if args.live is not None:
        from softprio.live import for_episode
        from softprio.scenario import build_episode

        live = for_episode(build_episode(scenario), args.live)
        print(f"live view: {live.url}", flush=True)
    try:
        if scenario.connection.type == "simulation":
            result = run_episode(scenario, progress=not args.quiet and live is None, live=live)
        else:
            from softprio.realtime.session import run_connected

            hold = scenario.connection.until_converged
            length = f"for {scenario.control.duration:g} s" if hold is None else (
                f"until converged for {hold:g} s (at most {scenario.control.duration:g} s)")  # fmt: skip
            print(f"running {scenario.name} on {_where(scenario)} at {1 / scenario.control.dt:.0f} Hz {length}",
                  flush=True)  # fmt: skip
            result = run_connected(scenario, live=live)
    finally:
        if live is not None:
            live.close()
    if args.reachability is not None:
        result.summary["goal"]["posture_search"] = _posture_search(scenario, *args.reachability)
    write_run(result, scenario, out, figures=not args.no_figures)
    if args.view:
        from softprio.view import write_replay

        write_replay(out)
    print(_headline(result.summary))
    print(
        f"wrote {out}/ (run.npz, summary.json, scenario.yaml{'' if args.no_figures else ', alpha.png, objectives.png'})"
    )
    if args.json:
        from softprio.fileio import strict_json

        print(strict_json(result.summary))
    if "loop" in result.summary:
        print(_loop_line(result.summary["loop"]))
    fault = result.summary.get("fault")
    if fault:
        stop = f"; braked to rest in {fault['stop_time_s']:.3f} s" if fault.get("stopped") else ""
        print(f"softprio: error: {fault['kind']} at t = {fault['at_s']:.3f} s: {fault['message']}{stop}; "
              f"the run folder holds every period up to it", file=sys.stderr)  # fmt: skip
        return 3
    return 0


def _where(scenario) -> str:
    c = scenario.connection
    return "softprio's own plant (real-time loop)" if c.type == "plant" else f"{c.type}:{c.host}"


def _loop_line(loop: dict) -> str:
    j = loop["jitter_us"]
    latency = loop["command_to_state_latency_s"]
    host = loop["host"]
    return (f"loop: {loop['ticks']} ticks at {loop['rate_hz']:.0f} Hz, {loop['deadline_misses']} deadline misses "
            f"({loop['safe_commands']} safe commands), jitter median {j['median']:.0f} µs / p99 {j['p99']:.0f} µs, "
            f"loop median {loop['loop_time_us']['median']:.0f} µs"
            + (f", command-to-state latency {latency * 1e3:.0f} ms" if latency is not None else "")
            + (f"; host watchdog brakes {host['watchdog_brakes']}" if host["forwarded"] else ""))  # fmt: skip


def _posture_search(scenario, position_m: float, alignment: float) -> dict:
    """softprio.runs.reachability.posture_search on the scenario's world at its end, as a dict."""
    from dataclasses import asdict

    from softprio.runs.reachability import posture_search
    from softprio.scenario import build_episode

    ep = build_episode(scenario)
    ep.controller.bind(ep.world.scene(0.0))
    found = posture_search(ep, ep.world.scene(scenario.control.duration), position_m, alignment, 1e-3)
    verdict = "skipped: " + found.skipped if found.skipped else ("found" if found.found else "none found")
    print(f"goal posture search ({found.starts} starts): {verdict}; best {found.position_m * 1000:.1f} mm, "
          f"alignment {found.alignment:.4f}, worst margin {found.margin_m * 1000:+.1f} mm")  # fmt: skip
    return asdict(found)


def _cmd_bench(args: argparse.Namespace) -> int:
    from softprio.bench.runner import run_suites

    written = run_suites(args.suite, args.quick, Path(args.out))
    print(f"wrote {', '.join(str(p) for p in written)} (and .json next to each)")
    return 0


def _cmd_compile(args: argparse.Namespace) -> int:
    import warnings

    from softprio.precompile import compile_all

    with warnings.catch_warnings():  # the warm-up scenes' relaxed ticks are not the user's
        warnings.simplefilter("ignore")
        compile_all()
    return 0


def _cmd_robot(args: argparse.Namespace) -> int:
    import json

    from softprio.robot import Robot
    from softprio.robot_info import describe, text

    path = Path(args.name)
    if path.suffix.lower() == ".urdf":
        robot = Robot.from_urdf(path)
    elif path.suffix.lower() in (".xml", ".mjcf"):
        robot = Robot.from_mjcf(path)
    else:
        robot = Robot.from_name(args.name)
    info = describe(robot, args.q, args.frame)
    print(json.dumps(info, indent=2) if args.json else text(info))
    return 0


def _cmd_new(args: argparse.Namespace) -> int:
    from softprio.fileio import atomic_write_text
    from softprio.scaffold import starter_scenario, starter_yaml

    out = Path(args.out or f"{safe_name(args.robot)}-starter.yaml")
    if out.exists() and not args.force:
        raise SoftprioError(f"{out} exists; pass --force to replace it")
    scene, check = starter_scenario(args.robot, args.frame, args.seed)
    command = f"softprio new {args.robot}" + (f" --frame {args.frame}" if args.frame else "") + f" --seed {args.seed}"
    atomic_write_text(out, starter_yaml(scene, check, command))
    print(f"wrote {out}: {check['final_distance_m'] * 1000:.1f} mm from the goal in its check run, worst margin "
          f"{check['worst_margin_m'] * 1000:+.1f} mm; run it with: softprio run {out}")  # fmt: skip
    return 0


def _cmd_franky_sim(args: argparse.Namespace) -> int:
    from softprio.connection.frankysim import serve

    serve(args.host, not args.stock_gains, args.trace)
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from softprio.view import write_replay

    out = write_replay(Path(args.run_dir), Path(args.out) if args.out else None)
    print(f"wrote {out} (open it in a browser; it needs no server or network)")
    return 0


def _cmd_learn(args: argparse.Namespace) -> int:
    from softprio.learning import learn, save_learning
    from softprio.scenario import load_scenario

    overrides = [*args.set, "tuner.method=fixed"]
    if args.duration is not None:
        overrides.append(f"control.duration={args.duration}")
    scenario = load_scenario(args.scenario, overrides)
    result = learn(
        scenario, args.param, args.basis, args.population, args.generations, args.seed, not args.quiet, args.workers,
        args.restarts,
    )  # fmt: skip
    weights = save_learning(result, scenario, Path(args.out))
    first, last = result.curve[0]["best"], result.curve[-1]["best_so_far"]
    print(f"{scenario.name}: fitness {first:.4g} (generation 0) -> {last:.4g}; wrote {weights}")
    return 0


def _cmd_campaign(args: argparse.Namespace) -> int:
    from softprio.campaign import load_campaign, run_campaign, summarize_campaign
    from softprio.campaign.reachability import check_reachability

    if args.overview:
        from softprio.campaign.overview import write_overview

        print(f"wrote {write_overview(Path(args.spec))}")
        return 0
    spec = load_campaign(args.spec)
    if args.methods:
        from softprio.campaign.spec import select_methods

        spec = select_methods(spec, [m.strip() for m in args.methods.split(",") if m.strip()])
    out = Path(args.out) if args.out else Path("runs") / "campaigns" / safe_name(spec.name)
    writable_folder(out)
    run_campaign(
        spec, out, args.episodes, args.workers, args.scheduler, progress=not args.quiet, fresh=args.fresh,
        redo=tuple(args.redo),
    )  # fmt: skip
    check_reachability(spec, out, progress=not args.quiet)
    summary = summarize_campaign(out)
    for name, m in summary["methods"].items():
        lo, hi = m["success_ci95"]
        print(
            f"{name:14s} success {m['success_rate']:.0%} [{lo:.0%}, {hi:.0%}]  violation {m['violation_rate']:.0%}  "
            f"worst margin {m['worst_margin_m'] * 1000:+.1f} mm  retried {m['retried']}  failed {m['failed']}"
        )
    print(f"wrote {out}/report.md")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from softprio.reproduce.report import reproduce

    report = reproduce(Path(args.out), quick=args.quick, progress=not args.quiet)
    print(f"wrote {report}")
    return 0


def _cmd_tables(args: argparse.Namespace) -> int:
    from softprio.doctables import stale

    root = Path(args.root)
    changed = stale(root, write=not args.check)
    for path in changed:
        print(f"{'out of date' if args.check else 'wrote'}: {path.relative_to(root)}")
    if args.check and changed:
        print("softprio tables: run `softprio tables` (or `make tables`) to rewrite them", file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    parser = argparse.ArgumentParser(prog="softprio", description="Real-time tuning of soft task priorities with QP.")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("scenarios", help="list the built-in scenarios").set_defaults(func=_cmd_scenarios)

    show = sub.add_parser("show", help="print a scenario with every default filled in")
    show.add_argument("scenario", help="built-in name or YAML file")
    show.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    show.set_defaults(func=_cmd_show)

    run = sub.add_parser("run", help="run a scenario and write run file, summary and figures")
    run.add_argument("scenario", help="built-in name or YAML file")
    run.add_argument(
        "--method",
        choices=["qp", "fixed", "bo", "learned", "pink", "mink", "hqp"],
        help="weight tuner, or a peer: pink, mink, hqp (default: the file's)",
    )
    run.add_argument("--weights", help="weights.json from softprio learn (implies --method learned)")
    run.add_argument("--out", help="output folder (default runs/NAME-METHOD)")
    run.add_argument("--duration", type=float, help="episode length [s]")
    run.add_argument("--seed", type=int)
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field, e.g. --set tuner.smoothing=0.5 --set tasks.0.kp=30",
    )
    run.add_argument(
        "--robot",
        metavar="KIND:HOST",
        help="run on a robot in the real-time loop: franka:HOST (franky), ur:HOST (ur_rtde), or plant "
        "(softprio's own plant at wall-clock rate); sets the scenario's connection block",
    )
    run.add_argument("--move-to-start", action="store_true", help="with --robot: move to start.q first")
    run.add_argument(
        "--until-converged",
        type=float,
        metavar="SECONDS",
        help="with --robot: end once every objective has been converged this long (--duration: the longest)",
    )
    run.add_argument(
        "--live",
        type=int,
        nargs="?",
        const=8080,
        metavar="PORT",
        help="show the run live in the browser at http://127.0.0.1:PORT (viser; default 8080) while it goes",
    )
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument("--json", action="store_true", help="also print summary.json")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--view", action="store_true", help="also write view.html, a 3-D replay of the run")
    run.add_argument(
        "--reachability",
        nargs=2,
        type=float,
        metavar=("POSITION_M", "ALIGNMENT"),
        help="also search a posture that meets these goal tolerances (e.g. 0.005 0.02) clear of every constraint "
        "in the scene at the run's end (summary goal.posture_search)",
    )
    run.set_defaults(func=_cmd_run)

    from softprio.bench.runner import SUITES

    bench = sub.add_parser("bench", help="run benchmark suites; print and save their tables")
    bench.add_argument("suite", nargs="*", help=f"suites to run (default all): {', '.join(SUITES)}")
    bench.add_argument("--quick", action="store_true", help="few ticks: a smoke run, not a measurement")
    bench.add_argument(
        "--out", default="runs/bench",
        help="folder for <suite>.json and <suite>.md (default runs/bench; the committed tables: benchmarks/results)",
    )  # fmt: skip
    bench.set_defaults(func=_cmd_bench)

    sub.add_parser(
        "compile", help="compile and cache the control tick now (else the first controller of an install waits)"
    ).set_defaults(func=_cmd_compile)

    rob = sub.add_parser("robot", help="a robot's joints, limits and frames; where a frame is at a posture")
    rob.add_argument("name", help="robot name (softprio.available_robots()), or a .urdf or MJCF (.xml) file")
    rob.add_argument("--q", type=float, nargs="+", metavar="RAD", help="joint positions of a posture [rad]")
    rob.add_argument("--frame", help="the frame to place at --q (default: the last frame, usually the tool)")
    rob.add_argument("--json", action="store_true", help="print it as JSON")
    rob.set_defaults(func=_cmd_robot)

    new = sub.add_parser("new", help="write a runnable starter scenario for a robot, checked by running it first")
    new.add_argument("robot", help="robot name (softprio.available_robots())")
    new.add_argument("--frame", help="the tool frame (default: the last frame)")
    new.add_argument("--out", help="YAML file to write (default ROBOT-starter.yaml)")
    new.add_argument("--seed", type=int, default=0, help="which start, goal and ball are drawn")
    new.add_argument("--force", action="store_true", help="replace an existing file")
    new.set_defaults(func=_cmd_new)

    sim = sub.add_parser("franky-sim", help="serve a simulated Franka FR3 (franky-sim) for --robot franka:HOST")
    sim.add_argument("--host", default="127.0.0.1", help="loopback address to serve on")
    sim.add_argument("--stock-gains", action="store_true", help="franky-sim's own joint gains (joint 7 unstable)")
    sim.add_argument("--trace", help="append 'monotonic time, largest joint speed' per 1 ms step to this file")
    sim.set_defaults(func=_cmd_franky_sim)

    view = sub.add_parser("view", help="write a self-contained HTML 3-D replay of a run folder")
    view.add_argument("run_dir", help="a folder written by softprio run")
    view.add_argument("--out", help="HTML file (default RUN_DIR/view.html)")
    view.set_defaults(func=_cmd_view)

    lrn = sub.add_parser("learn", help="learn task weights offline with CMA-ES; writes weights.json")
    lrn.add_argument("scenario", help="built-in name or YAML file")
    lrn.add_argument("--out", required=True, help="folder for weights.json, learning.json, learning_curve.png")
    lrn.add_argument("--param", choices=["constant", "rbf"], default="rbf", help="weights constant or α(t) (RBF)")
    from softprio.learning import LearningBudget

    budget = LearningBudget()
    lrn.add_argument("--basis", type=int, default=budget.basis, help="RBF basis functions per task")
    lrn.add_argument("--population", type=int, default=budget.population)
    lrn.add_argument("--generations", type=int, default=budget.generations, help="per restart")
    lrn.add_argument("--restarts", type=int, default=budget.restarts, help="IPOP restarts (population ×2 each)")
    lrn.add_argument("--seed", type=int, default=0)
    lrn.add_argument("--workers", type=int, default=0, help="evaluate each generation on a Dask LocalCluster")
    lrn.add_argument("--duration", type=float, help="episode length [s]")
    lrn.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    lrn.add_argument("--quiet", action="store_true")
    lrn.set_defaults(func=_cmd_learn)

    camp = sub.add_parser("campaign", help="run a statistical campaign over random scenes on Dask")
    camp.add_argument("spec", help="built-in campaign name or YAML file (with --overview: a folder of campaigns)")
    camp.add_argument("--episodes", type=int, help="episodes per method (default: the spec's)")
    camp.add_argument("--methods", metavar="A,B", help="run only these of the spec's methods (comma-separated)")
    where = camp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (0 = in this process)")
    where.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    camp.add_argument(
        "--out", help="output folder (default runs/campaigns/NAME; committed ones: campaigns/NAME); re-running resumes"
    )
    camp.add_argument("--fresh", action="store_true", help="delete the episodes in --out first and start over")
    camp.add_argument(
        "--redo", action="append", default=[], metavar="METHOD",
        help="delete this method's episodes (and learned weights) in --out first and rerun them (repeatable); "
        "the other methods' episodes are kept when their definition is unchanged",
    )  # fmt: skip
    camp.add_argument("--quiet", action="store_true")
    camp.add_argument(
        "--overview", action="store_true",
        help="write SPEC/overview.md, one table per campaign folder under SPEC (e.g. campaigns), and stop",
    )  # fmt: skip
    camp.set_defaults(func=_cmd_campaign)

    repro = sub.add_parser("reproduce", help="run every experiment of the paper and write report.md")
    repro.add_argument("--quick", action="store_true", help="shorter horizons and fewer BO steps (≈ 1 min)")
    repro.add_argument(
        "--out", default="runs/reproduce",
        help="output folder (default runs/reproduce; the committed report: reproduction)",
    )  # fmt: skip
    repro.add_argument("--quiet", action="store_true", help="no progress bar")
    repro.set_defaults(func=_cmd_reproduce)

    tables = sub.add_parser(
        "tables", help="rewrite the measured tables of README.md and docs/ from the committed results",
    )  # fmt: skip
    tables.add_argument("--check", action="store_true", help="write nothing; exit 1 if a table is out of date")
    tables.add_argument("--root", default=".", help="the repository (default: the current folder)")
    tables.set_defaults(func=_cmd_tables)

    add_camera_commands(sub)
    return parser


def safe_name(name: str) -> str:
    """A file-name-safe form of a scenario or campaign name (no separators, no '..')."""
    cleaned = re.sub(r"\.{2,}", "_", re.sub(r"[^A-Za-z0-9._-]+", "_", name)).strip("._") or "unnamed"
    return cleaned[:100]


def writable_folder(path: Path) -> None:
    """Create ``path`` (a folder) or raise a SoftprioError saying why it cannot be written."""
    if path.exists() and not path.is_dir():
        raise SoftprioError(f"--out {path}: exists and is not a folder")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise SoftprioError(f"--out {path}: {parent} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".softprio-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise SoftprioError(f"--out {path}: cannot write there ({exc.strerror})") from None


#: Optional dependencies by top-level module, and the extra that installs them.
EXTRAS = {
    "dask": "campaign", "distributed": "campaign", "pyarrow": "campaign", "pandas": "campaign",
    "mujoco": "physics", "quadprog": "solvers", "proxsuite": "bench", "osqp": "bench", "piqp": "bench",
    "clarabel": "bench", "pink": "peers", "mink": "peers", "playwright": "dev",
}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Entry point; softprio errors become one line on stderr and exit code 2."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (SoftprioError, ValueError) as exc:
        print(f"softprio: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        top = (exc.name or "").split(".")[0]
        if top not in EXTRAS:
            raise
        extra = EXTRAS[top]
        print(f"softprio: error: this needs the optional dependency {top!r}: pip install 'softprio[{extra}]'",
              file=sys.stderr)  # fmt: skip
        return 2
    except KeyboardInterrupt:
        print("softprio: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `softprio scenarios | head -1`
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")
        return 0


if __name__ == "__main__":
    sys.exit(main())
