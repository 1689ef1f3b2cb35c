"""The 3-D replay: self-contained HTML with every frame, checked in a real headless Chromium."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from softprio.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: XML namespace identifiers inside the inlined three.js/meshcat code: names, never fetched.
NAMESPACES = {"http://www.w3.org/1999/xhtml", "http://www.w3.org/2000/svg", "http://www.w3.org/1999/xlink"}
BROWSER_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-quic",
]  # fmt: skip


@pytest.fixture(scope="module")
def replay(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    run_dir = tmp_path_factory.mktemp("run")
    assert main(["run", "paper-static", "--duration", "2.0", "--out", str(run_dir), "--quiet", "--view"]) == 0
    return run_dir / "view.html", json.loads((run_dir / "summary.json").read_text())


def test_html_has_every_frame_and_no_external_url(replay: tuple[Path, dict]) -> None:
    html_path, summary = replay
    html = html_path.read_text()
    run = json.loads(re.search(r'<script id="softprio-run" type="application/json">(.*?)</script>', html, re.S)[1])
    assert len(run["times"]) == len(run["q"]) == summary["ticks"]
    # A URL needs a host; meshcat's `ws://${location.host}` template (live-server mode only) has none.
    urls = set(re.findall(r"(?:https?|wss?)://[A-Za-z0-9][A-Za-z0-9._~:/?#@!$&'()*+,;=%-]*", html)) - NAMESPACES
    assert urls == set(), urls


def test_view_command_and_bad_folder(
    replay: tuple[Path, dict], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "again.html"
    assert main(["view", str(replay[0].parent), "--out", str(out)]) == 0
    assert out.stat().st_size > 1_000_000
    assert main(["view", str(tmp_path)]) == 2
    assert "not a run folder" in capsys.readouterr().err


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (Debian package 'chromium'; make test installs it)")
def test_replay_renders_in_headless_chromium(replay: tuple[Path, dict], tmp_path: Path) -> None:
    from PIL import Image
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 800})
        page.goto(replay[0].resolve().as_uri())
        page.wait_for_function("typeof viewer !== 'undefined' && viewer.animator.duration > 0", timeout=90_000)
        page.evaluate("window.softprioSeek(0.0)")
        page.wait_for_timeout(1500)
        page.screenshot(path=str(tmp_path / "t0.png"))
        page.evaluate("window.softprioSeek(1.9)")
        page.wait_for_timeout(1000)
        page.screenshot(path=str(tmp_path / "t1.png"))
        browser.close()
    a = np.asarray(Image.open(tmp_path / "t0.png").convert("RGB"), dtype=float)[:, :860]  # the 3-D pane
    b = np.asarray(Image.open(tmp_path / "t1.png").convert("RGB"), dtype=float)[:, :860]
    assert a.std() > 10  # not a blank canvas
    # The UR5's meshes are light grey; the background is a blue gradient.
    grey = (np.abs(a[..., 0] - a[..., 2]) < 12) & (a.min(axis=2) > 150)
    assert grey.sum() > 2000
    assert np.abs(a - b).mean() > 0.5 and (np.abs(a - b).max(axis=2) > 40).sum() > 500  # the slider moved the arm


def test_replay_of_a_humanoid_with_primitive_shapes(tmp_path: Path) -> None:
    """Talos' visual model has cylinders besides meshes: the replay builds, and a cylinder is
    drawn with its coal length along its z axis (meshcat's cylinders lie along y)."""
    import meshcat.geometry as g

    from softprio.robot import Robot
    from softprio.view import _primitive

    assert main(["run", "talos-static", "--duration", "0.05", "--out", str(tmp_path), "--quiet", "--no-figures"]) == 0
    assert main(["view", str(tmp_path)]) == 0
    assert (tmp_path / "view.html").stat().st_size > 1_000_000
    talos = Robot.from_name("talos", locked_joints=["root_joint", "leg_*"])
    cylinders = [o for o in talos.visual_model.geometryObjects if type(o.geometry).__name__ == "Cylinder"]
    assert cylinders
    shape, turn = _primitive(cylinders[0], g)
    assert shape.lower({})["type"] == "CylinderGeometry"
    assert shape.height == pytest.approx(2 * cylinders[0].geometry.halfLength)
    np.testing.assert_allclose(turn[:3, :3] @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])


PAYLOAD = '</script><img src=x onerror="window.__pwned=1"><!--'


@pytest.fixture(scope="module")
def hostile_replay(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run whose scenario name and method carry HTML/script payloads."""
    run_dir = tmp_path_factory.mktemp("hostile")
    scenario = run_dir / "hostile.yaml"
    from softprio.scenario import dump, load_scenario

    sc = load_scenario("paper-static", ["control.duration=0.2"])
    text = dump(sc).replace("name: paper-static", "name: " + json.dumps(PAYLOAD), 1)
    scenario.write_text(text)
    out = run_dir / "run"
    assert main(["run", str(scenario), "--out", str(out), "--quiet", "--view"]) == 0
    return out / "view.html"


def test_names_are_escaped_in_the_replay(hostile_replay: Path) -> None:
    html = hostile_replay.read_text()
    assert PAYLOAD not in html and "<img src=x" not in html
    block = re.search(r'<script id="softprio-run" type="application/json">(.*?)</script>', html, re.S)[1]
    assert json.loads(block)["scenario"] == PAYLOAD  # the data survive, escaped


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (Debian package 'chromium'; make test installs it)")
def test_payload_does_not_run_in_headless_chromium(hostile_replay: Path) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        page = browser.new_page()
        page.goto(hostile_replay.resolve().as_uri())
        page.wait_for_function("typeof window.softprioSeek === 'function'", timeout=90_000)
        assert page.evaluate("window.__pwned === undefined")
        assert PAYLOAD in page.inner_text("#softprio-panel")  # shown as text
        page.evaluate("window.softprioSeek(0.1)")  # the panel still works
        browser.close()


def test_replay_opens_no_socket_and_starts_no_process(replay: tuple[Path, dict], tmp_path: Path, monkeypatch) -> None:
    """The replay is built in process: no meshcat server, no listening socket, nothing left behind."""
    import socket
    import subprocess

    def refuse(*args, **kwargs):
        raise AssertionError("the replay tried to open a server")

    monkeypatch.setattr(socket.socket, "bind", refuse)
    monkeypatch.setattr(socket.socket, "listen", refuse)
    monkeypatch.setattr(subprocess, "Popen", refuse)
    assert main(["view", str(replay[0].parent), "--out", str(tmp_path / "offline.html")]) == 0
    assert (tmp_path / "offline.html").stat().st_size > 1_000_000


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (Debian package 'chromium'; make test installs it)")
def test_the_first_frame_shows_the_obstacle_where_it_is_before_the_slider_moves(replay: tuple[Path, dict]) -> None:
    from playwright.sync_api import sync_playwright

    from softprio.runs.recorder import load_run

    arrays, _ = load_run(replay[0].parent / "run.npz")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        page = browser.new_page()
        page.goto(replay[0].resolve().as_uri())
        page.wait_for_function("typeof viewer !== 'undefined' && viewer.animator.duration > 0", timeout=90_000)
        where = page.evaluate(
            # in meshcat's frame (z up): the obstacle's own transform, below the root's y-up rotation
            "(() => { const o = viewer.scene_tree.find(['meshcat', 'softprio', 'obstacles', 'ball']).object;"
            " o.updateMatrix(); return [o.matrix.elements[12], o.matrix.elements[13], o.matrix.elements[14]]; })()"
        )
        browser.close()
    np.testing.assert_allclose(where, arrays["obstacles"][0, 0], atol=1e-6)
