"""More than a hundred malformed inputs, each answered by one line ``softprio: error: ...`` naming
what is wrong and exit code 2 - never a traceback, never a run that silently does something else.
Classes: non-finite and out-of-range numbers, wrong types and lengths, unknown names, bad timing,
malformed YAML (duplicate keys, aliases, depth), malformed campaign specs, bad output paths, bad
run folders for the replay, and the Python API's own checks."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.cli import main

# (override, a fragment the error must contain)
OVERRIDES = [
    ("control.duration=.inf", "control.duration"),
    ("control.duration=.nan", "control.duration"),
    ("control.duration=-1", "control.duration"),
    ("control.duration=0", "control.duration"),
    ("control.duration=1e9", "control.duration"),  # YAML 1.1 reads 1e9 as a string
    ("control.duration=1.0e+9", "ticks"),
    ("control.dt=.inf", "control.dt"),
    ("control.dt=0", "control.dt"),
    ("control.dt=-0.01", "control.dt"),
    ("control.dt=9", "longer than the duration"),
    ("control.dt=0.03", "does not divide"),
    ("control.dt=true", "control.dt"),
    ("control.level=torques", "control.level"),
    ("control.implementation=fast", "control.implementation"),
    ("robot.name=ur55", "ur55"),
    ("robot.name=cassie2", "cassie2"),
    ("robot.acceleration_limit=[1, 2]", "acceleration_limit"),
    ("robot.acceleration_limit=.inf", "acceleration_limit"),
    ("robot.acceleration_limit=-3", "acceleration"),
    ("robot.joint_damping=[1, 2]", "joint_damping"),
    ("robot.joint_damping=.nan", "joint_damping"),
    ("robot.locked_joints=[no_such_joint]", "no_such_joint"),
    ("start.q=[0, 0, 0]", "start.q"),
    ("start.q=[.nan, 0, 0, 0, 0, 0]", "start.q"),
    ("start.q=[.inf, 0, 0, 0, 0, 0]", "start.q"),
    ("start.q=[true, 0, 0, 0, 0, 0]", "q"),
    ("start.v=[0, 0]", "start.v"),
    ("start.v=[.nan, 0, 0, 0, 0, 0]", "start.v"),
    ("start=5", "start"),
    ("tasks=[]", "tasks"),
    ("tasks.0.kp=.inf", "kp"),
    ("tasks.0.kp=.nan", "kp"),
    ("tasks.0.kp=-1", "kp"),
    ("tasks.0.kp=true", "kp"),
    ("tasks.0.kd=.inf", "kd"),
    ("tasks.0.kd=false", "kd"),
    ("tasks.0.damping=.nan", "damping"),
    ("tasks.0.damping=-0.1", "damping"),
    ("tasks.0.frame=no_frame", "no_frame"),
    ("tasks.0.target=nowhere", "nowhere"),
    ("tasks.0.type=teleport", "tasks.0"),
    ("tasks.0.colour=red", "colour"),
    ("tasks.1.axis=w", "axis"),
    ("tasks.1.direction=[0, 0, 0]", "direction"),
    ("tasks.1.direction=[.nan, 1, 0]", "direction"),
    ("tasks.1.direction=[1, 0]", "direction"),
    ("tasks.2.q=[0, 0]", "tasks.2.q"),
    ("tasks.2.q=[.nan, 0, 0, 0, 0, 0]", "tasks.2"),
    ("tasks.2.mask=[true, false]", "tasks.2.mask"),
    ("tasks.1.name=position", "unique"),
    ("objectives.0.weight=.inf", "weight"),
    ("objectives.0.weight=-1", "weight"),
    ("objectives.0.weight=true", "weight"),
    ("objectives.0.form=cubic", "form"),
    ("objectives.0.frame=nope", "nope"),
    ("objectives.0.target=nope", "nope"),
    ("objectives.1.direction=[.inf, 0, 0]", "direction"),
    ("constraints.0.gain=.inf", "gain"),
    ("constraints.0.gain=0", "gain"),
    ("constraints.0.gain=true", "gain"),
    ("constraints.0.safety_distance=.nan", "safety_distance"),
    ("constraints.0.safety_distance=-0.1", "safety_distance"),
    ("constraints.0.bound=.nan", "bound"),
    ("constraints.0.inflation=.inf", "inflation"),
    ("constraints.0.inflation=-0.01", "inflation"),
    ("constraints.0.kind=maybe", "kind"),
    ("constraints.0.obstacle=ghost", "ghost"),
    ("constraints.0.frame=ghost_link", "ghost_link"),
    ("world.obstacles.ball.motion.position=[.nan, 0, 0]", "position"),
    ("world.obstacles.ball.motion.position=[.inf, 0, 0]", "position"),
    ("world.obstacles.ball.motion.position=[0, 0]", "position"),
    ("world.obstacles.ball.motion.type=teleport", "motion"),
    ("world.obstacles.ball.radius=.inf", "radius"),
    ("world.obstacles.ball.radius=-1", "radius"),
    ("world.targets.goal.motion.position=[.nan, 0, 0]", "position"),
    ("world.targets.goal.motion={type: linear, position: [0.6, -0.5, 0.11], velocity: [.inf, 0, 0]}", "velocity"),
    ("world.targets.goal.motion={type: circular, center: [0, 0, 0], radius: -1, rate: 1}", "radius"),
    (
        "world.targets.goal.motion={type: random_walk, start: [0, 0, 0], low: [0, 0, 0], high: [1, 1, 1], speed: 0}",
        "speed",
    ),
    ("sensor.rate=.inf", "sensor.rate"),
    ("sensor.rate=0", "sensor.rate"),
    ("sensor.noise_std=.inf", "noise_std"),
    ("sensor.noise_std=-1", "noise_std"),
    ("sensor.latency=.inf", "latency"),
    ("sensor.latency=-0.1", "latency"),
    ("sensor.estimator=kalman", "estimator"),
    ("sensor.window=1", "window"),
    ("limits.position=maybe", "limits.position"),
    ("tuner.method=magic", "tuner.method"),
    ("tuner.solver=nosuchsolver", "nosuchsolver"),
    ("tuner.q_rule=random", "q_rule"),
    ("tuner.q_fixed=0", "q_fixed"),
    ("tuner.smoothing=.inf", "smoothing"),
    ("tuner.smoothing=-1", "smoothing"),
    ("tuner.smoothing_rule=sometimes", "smoothing_rule"),
    ("tuner.slack_weight=.inf", "slack_weight"),
    ("tuner.slack_weight=0", "slack_weight"),
    ("tuner.fixed_weights=[1, 1]", "fixed_weights"),
    ("tuner.fixed_weights=[2, 1, 1]", "fixed"),
    ("tuner.bo_evaluations=0", "bo_evaluations"),
    ("tuner.bo_retune_rate=.inf", "bo_retune_rate"),
    ("tuner.method=learned", "weights_file"),
    ("safety.slide_activation=0", "slide_activation"),
    ("safety.slide_activation=.inf", "slide_activation"),
    ("safety.slide_circulation=1.5", "slide_circulation"),
    ("safety.escape_metric=mass", "escape_metric"),
    ("safety.slide_tasks=[nope]", "slide_tasks"),
    ("safety.circulation_direction=[1, 0]", "circulation_direction"),
    ("safety.circulation_direction=[.nan, 0, 0, 0, 0, 0]", "circulation_direction"),
    ("plant.type=bullet", "plant.type"),
    ("plant.type=mujoco", "torque"),
    ("control.level=torque", "mujoco"),
    ("seed=1.5", "seed"),
    ("nonsense_field=1", "nonsense_field"),
    ("tasks.9.kp=1", "index"),
    ("tasks.x.kp=1", "index"),
    ("control.dt.sub=1", "mapping"),
    ("justakey", "key=value"),
    ("tasks.0={a: [1, 2}", "YAML"),
    ("world.obstacles.ball.motion.position=[0.6, 0.011, 0.567]", "safety sphere"),
]


def _one_line_error(capsys, argv: list[str], fragment: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("softprio: error:") and "\n" not in err, err
    assert "Traceback" not in err
    assert fragment.lower() in err.lower(), f"{fragment!r} not named in: {err}"


@pytest.mark.parametrize("override, fragment", OVERRIDES, ids=[o for o, _ in OVERRIDES])
def test_bad_override_is_one_named_line(capsys, tmp_path, override: str, fragment: str) -> None:
    _one_line_error(capsys, ["run", "paper-static", "--set", override, "--out", str(tmp_path / "o"), "--quiet",
                             "--no-figures"], fragment)  # fmt: skip


YAML_FILES = {
    "duplicate-key": ("name: a\nname: b\n", "duplicate key"),
    "alias": ("name: &n x\ndescription: *n\n", "aliases"),
    "billion-laughs": ("a: &a [1, 1]\nb: &b [*a, *a]\nc: [*b, *b]\n", "aliases"),
    "deep": ("x: " + "[" * 600 + "]" * 600 + "\n", "nested"),
    "deep-map": ("".join("  " * i + f"k{i}:\n" for i in range(200)) + "  " * 200 + "v: 1\n", "nested"),
    "not-a-mapping": ("- 1\n- 2\n", "mapping"),
    "broken": ("name: [unclosed\n", "YAML"),
    "tab": ("name:\t\tx\n\tbad: 1\n", "YAML"),
    "huge": ("# " + "x" * 1_100_000 + "\nname: a\n", "kB"),
    "empty": ("", "mapping"),
}


@pytest.mark.parametrize("case", list(YAML_FILES))
@pytest.mark.parametrize("command", ["run", "show"])
def test_malformed_scenario_file(capsys, tmp_path, case: str, command: str) -> None:
    text, fragment = YAML_FILES[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    argv = [command, str(path)] + (["--out", str(tmp_path / "o"), "--quiet"] if command == "run" else [])
    _one_line_error(capsys, argv, fragment)


CAMPAIGNS = {
    "billion-laughs": ("name: c\nbase: paper-static\nm: &m {qp: {}}\nmethods: *m\n", "aliases"),
    "episodes": ("name: c\nbase: paper-static\nepisodes: 10000000\nmethods: {qp: {}}\n", "episodes"),
    "nan": (
        "name: c\nbase: paper-static\nvary: {seed: {type: uniform, low: .nan, high: 1}}\nmethods: {qp: {}}\n",
        "low",
    ),
    "no-methods": ("name: c\nbase: paper-static\nmethods: {}\n", "methods"),
    "duplicate": ("name: c\nname: d\nbase: paper-static\nmethods: {qp: {}}\n", "duplicate key"),
    "unknown-field": ("name: c\nbase: paper-static\nmethods: {qp: {}}\nworkers: 3\n", "workers"),
    "bad-distribution": ("name: c\nbase: paper-static\nvary: {seed: {type: cauchy}}\nmethods: {qp: {}}\n", "vary"),
    "missing-file": (None, "no built-in campaign"),
}


@pytest.mark.parametrize("case", list(CAMPAIGNS))
def test_malformed_campaign_spec(capsys, tmp_path, case: str) -> None:
    text, fragment = CAMPAIGNS[case]
    path = tmp_path / f"{case}.yaml"
    if text is not None:
        path.write_text(text)
    _one_line_error(capsys, ["campaign", str(path), "--workers", "0", "--out", str(tmp_path / "c"), "--quiet"],
                    fragment)  # fmt: skip


def test_bad_output_paths_are_refused_before_simulating(capsys, tmp_path) -> None:
    afile = tmp_path / "file"
    afile.write_text("x")
    _one_line_error(capsys, ["run", "paper-static", "--out", str(afile), "--quiet"], "not a folder")
    _one_line_error(capsys, ["run", "paper-static", "--out", str(afile / "sub"), "--quiet"], "is a file")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if not (locked / "probe").parent.stat().st_mode & 0o200 or True:
            import os

            if os.geteuid() != 0:  # root may write anywhere: nothing to refuse then
                _one_line_error(capsys, ["run", "paper-static", "--out", str(locked / "x"), "--quiet"], "cannot write")
    finally:
        locked.chmod(0o700)


def test_replay_of_a_bad_run_folder(capsys, tmp_path) -> None:
    _one_line_error(capsys, ["view", str(tmp_path)], "not a run folder")
    run = tmp_path / "run"
    assert main(["run", "paper-static", "--duration", "0.1", "--out", str(run), "--quiet", "--no-figures"]) == 0
    capsys.readouterr()
    data = (run / "run.npz").read_bytes()
    (run / "run.npz").write_bytes(data[: len(data) // 2])
    _one_line_error(capsys, ["view", str(run)], "not a readable run file")


def test_default_output_names_cannot_escape_the_output_folder() -> None:
    from softprio.cli import safe_name

    for name in ["../../etc", "/abs/path", "a/../../b", "..", "", "x" * 500, "naïve name"]:
        clean = safe_name(name)
        assert "/" not in clean and ".." not in clean and clean and len(clean) <= 100


@pytest.mark.parametrize(
    "build",
    [
        lambda: __import__("softprio.tasks", fromlist=["x"]).FramePositionTask("p", "tool0", "goal", kp=np.nan, kd=1),
        lambda: __import__("softprio.tasks", fromlist=["x"]).PostureTask("p", np.array([np.inf] * 6), kp=1, kd=1),
        lambda: __import__("softprio.tasks", fromlist=["x"]).RepulsionTask("r", "tool0", "ball", np.inf, kp=1, kd=1),
        lambda: __import__("softprio.tuners", fromlist=["x"]).QPTuner(smoothing=np.inf),
        lambda: __import__("softprio.tuners", fromlist=["x"]).QPTuner(smoothing_rule="sometimes"),
        lambda: __import__("softprio.tuners", fromlist=["x"]).FixedWeights([np.nan]),
        lambda: __import__("softprio.safety", fromlist=["x"]).SafetySettings(slide_circulation=2.0),
    ],
)
def test_python_api_checks_its_arguments(build) -> None:
    with pytest.raises(ValueError):
        build()


def test_broken_urdf_is_one_line(capsys, tmp_path) -> None:
    urdf = tmp_path / "broken.urdf"
    urdf.write_text("<robot name='x'><link name='a'/><joint")
    _one_line_error(capsys, ["run", "paper-static", "--set", f"robot.urdf={urdf}", "--set", "robot.name=null",
                             "--out", str(tmp_path / "o"), "--quiet"], "not a valid URDF")  # fmt: skip


def test_missing_extra_is_one_line(capsys, tmp_path, monkeypatch) -> None:
    """Without the campaign extra, `softprio campaign` names the extra to install."""
    import builtins

    real_import = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name.split(".")[0] in ("dask", "distributed"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    _one_line_error(capsys, ["campaign", "static-placements", "--episodes", "1", "--workers", "2", "--out",
                             str(tmp_path / "c"), "--quiet"], "softprio[campaign]")  # fmt: skip


def test_a_kept_parse_is_never_shared() -> None:
    """load_yaml keeps the parse of a text (campaign episodes read the same file again), but
    every call gets its own objects: a caller's edit cannot reach the next caller."""
    from softprio.errors import ScenarioError
    from softprio.yamlio import load_yaml

    text = "a: {b: [1, 2]}\nc: x\n"
    first = load_yaml(text, "t")
    first["a"]["b"].append(3)
    assert load_yaml(text, "t") == {"a": {"b": [1, 2]}, "c": "x"}
    with pytest.raises(ScenarioError, match="duplicate key"):
        load_yaml("a: 1\na: 2\n", "t")
    with pytest.raises(ScenarioError, match="duplicate key"):  # an error is raised again, not remembered
        load_yaml("a: 1\na: 2\n", "t")
