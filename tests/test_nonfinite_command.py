"""No controller path returns a non-finite command: non-finite parameters are refused when
built, and a non-finite number that reaches the compiled tick anyway (a corrupted constant, a
non-finite joint state or scene) gives the reference's behaviour - a named error, or a counted
scene fallback - never a NaN command marked optimal. Property-based over random injections."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from softprio.errors import MeasurementError, ScenarioError, SoftprioError
from softprio.fast import compile_controller
from softprio.scenario import build_episode, load_scenario
from softprio.tasks import FramePositionTask, PostureTask

BAD = st.sampled_from([np.nan, np.inf, -np.inf, 1e308])


@pytest.fixture(scope="module")
def episode():
    ep = build_episode(load_scenario("paper-static-whole-arm"))
    fast = compile_controller(ep.controller, ep.world.scene(0.0))
    return ep, fast


def _assert_safe(out) -> None:
    assert np.isfinite(out.command).all() and np.isfinite(out.alpha).all()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(index=st.integers(min_value=0), value=BAD, which=st.sampled_from(["cf", "U"]))
def test_corrupted_compiled_constants_never_give_a_nan_command(episode, index: int, value: float, which: str) -> None:
    ep, fast = episode
    buf = fast._cf
    k = 3 + index % (buf.size - 3)  # not dt / q_fixed / smoothing: those are checked when built
    saved = buf[k]
    buf[k] = value
    try:
        out = fast.tick(ep.plant.q.copy(), ep.plant.v.copy(), ep.world.scene(0.0))
        _assert_safe(out)
    except SoftprioError:
        pass  # the reference's named error
    finally:
        buf[k] = saved
    _assert_safe(fast.tick(ep.plant.q.copy(), ep.plant.v.copy(), ep.world.scene(0.0)))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(joint=st.integers(0, 5), value=BAD, in_v=st.booleans())
def test_non_finite_joint_state_is_a_named_error_on_both_paths(episode, joint: int, value: float, in_v: bool) -> None:
    ep, fast = episode
    q, v = ep.plant.q.copy(), ep.plant.v.copy()
    (v if in_v else q)[joint] = value
    if np.isfinite(value):  # 1e308 is finite: both paths must give a finite command or a named error
        for ctrl in (fast, ep.controller):
            try:
                _assert_safe(ctrl.tick(q, v, ep.world.scene(0.0)))
            except SoftprioError:
                pass
        return
    for ctrl in (fast, ep.controller):
        with pytest.raises(MeasurementError, match=ep.robot.joint_names[joint]):
            ctrl.tick(q, v, ep.world.scene(0.0))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(axis=st.integers(0, 2), value=BAD)
def test_non_finite_scene_falls_back_and_is_counted(episode, axis: int, value: float) -> None:
    ep, fast = episode
    good = fast.tick(ep.plant.q.copy(), ep.plant.v.copy(), ep.world.scene(0.0))
    bad = ep.world.scene(0.0)
    p = bad.obstacles["ball"][0].copy()
    p[axis] = value
    bad.obstacles["ball"] = (p, np.zeros(3))
    before = fast.scene_fallbacks
    out = fast.tick(ep.plant.q.copy(), ep.plant.v.copy(), bad)
    _assert_safe(out)
    if not np.isfinite(value):
        assert out.scene_fallback and fast.scene_fallbacks == before + 1
        np.testing.assert_allclose(out.command, good.command)


@pytest.mark.parametrize(
    "override, field",
    [
        ("tasks.0.kp=.inf", "kp"),
        ("tasks.1.kd=.nan", "kd"),
        ("tasks.2.q=[.nan, 0, 0, 0, 0, 0]", "tasks.2.posture.q"),
        ("objectives.0.weight=.inf", "weight"),
        ("constraints.0.gain=.inf", "gain"),
        ("constraints.1.inflation=.inf", "inflation"),
    ],
)
def test_non_finite_parameters_are_refused_with_the_field_named(override: str, field: str) -> None:
    with pytest.raises((ScenarioError, ValueError), match=field):
        build_episode(load_scenario("paper-static-whole-arm", [override]))


def test_python_api_refuses_non_finite_gains_and_references() -> None:
    with pytest.raises(ValueError, match="kp must be finite"):
        FramePositionTask("p", "tool0", "goal", kp=np.inf, kd=1.0)
    with pytest.raises(ValueError, match="posture reference must be finite"):
        PostureTask("posture", np.array([np.nan, 0, 0, 0, 0, 0]), kp=1.0, kd=1.0)
