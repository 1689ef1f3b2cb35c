"""The live view (softprio run --live): served by viser in a process of its own while the run goes,
checked in a real headless Chromium: the robot drawn, the weights shown, the clock moving."""

from __future__ import annotations

import json
import re
import select
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("viser", reason="the live view needs viser (softprio[viewer])")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
BROWSER_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-quic",
]  # fmt: skip


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (Debian package 'chromium'; make test installs it)")
def test_a_run_is_shown_live_in_the_browser_while_it_goes(tmp_path: Path) -> None:
    from PIL import Image
    from playwright.sync_api import sync_playwright

    port = free_port()
    exe = Path(sys.executable).with_name("softprio")
    out = tmp_path / "run"
    proc = subprocess.Popen([str(exe), "run", "paper-static-improved", "--robot", "plant", "--duration", "8",
                             "--live", str(port), "--out", str(out), "--no-figures"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    ready, _, _ = select.select([proc.stdout], [], [], 120.0)
    line = proc.stdout.readline() if ready else ""
    assert line.startswith("live view: http://127.0.0.1:"), line
    clocks = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        page = browser.new_page(viewport={"width": 1200, "height": 800})
        page.goto(line.split()[-1])
        page.wait_for_selector("canvas", timeout=60_000)
        page.wait_for_function("document.body.innerText.includes('task priorities')", timeout=60_000)
        for _ in range(2):
            values = page.evaluate("Array.from(document.querySelectorAll('input')).map(i => i.value)")
            clocks += [float(v) for v in values if re.fullmatch(r"\d+\.\d\d", v)][:1]
            page.wait_for_timeout(1000)
        text = page.inner_text("body")
        page.screenshot(path=str(tmp_path / "live.png"))
        browser.close()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert all(name in text for name in ("position", "orientation", "posture")), text
    assert len(clocks) == 2 and clocks[1] > clocks[0], clocks  # live: the run's clock moves on the page
    shot = np.asarray(Image.open(tmp_path / "live.png").convert("RGB"), dtype=float)[:, :800]
    grey = (np.abs(shot[..., 0] - shot[..., 2]) < 12) & (shot.min(axis=2) > 120) & (shot.max(axis=2) < 235)
    assert grey.sum() > 300  # the UR5's light-grey meshes on the white background
    live = json.loads((out / "summary.json").read_text())["live"]
    assert live["frames_sent"] > 60 and live["viewer_alive"]


def test_a_port_in_use_gives_the_next_free_one_and_says_which() -> None:
    from softprio.live import LiveView

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        view = LiveView('{"name": "ur5"}', ["reach"], {}, [], port)
        try:
            assert view.url.startswith("http://127.0.0.1:") and view.url != f"http://127.0.0.1:{port}"
        finally:
            view.close()
