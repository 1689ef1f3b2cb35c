"""What a user reads about compiling: `softprio compile` reports one duration and does not tell
the user to run itself; a first controller that compiles without it says so, once."""

from __future__ import annotations

from softprio import precompile as warmup
from softprio.fast import cache, compile_controller
from softprio.scenario import build_episode, load_scenario


def test_softprio_compile_reports_once_and_does_not_advise_itself(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(cache, "marker_path", lambda: tmp_path / "compiled")
    monkeypatch.setattr(warmup, "SCENES", warmup.SCENES[:1])
    lines: list[str] = []
    warmup.compile_all(report=lines.append)
    err = capsys.readouterr().err
    assert "softprio compile" not in err and "compiled in" not in err, err
    assert len(lines) == 1 and lines[0].startswith("softprio: compiled the control tick") and lines[0].count(" s;") == 1
    assert (tmp_path / "compiled").exists() and not cache.compiling()


def test_a_first_controller_without_softprio_compile_says_it_compiles(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(cache, "marker_path", lambda: tmp_path / "compiled")
    ep = build_episode(load_scenario("paper-static", ["control.duration=0.05"]))
    compile_controller(ep.controller, ep.world.scene(0.0))
    err = capsys.readouterr().err
    assert err.count("compiling the control tick") == 1 and "'softprio compile' does it ahead" in err
    assert (tmp_path / "compiled").exists()
