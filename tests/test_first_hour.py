"""What a new user meets first: errors that name the field, a typed package, the command on PATH."""

from __future__ import annotations

import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

from softprio.errors import ScenarioError
from softprio.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("override, field, says", [
    ("seed=-1", "'seed'", "greater than or equal to 0"),
    ("control.duration=1.0e+9", "'control.duration'", "at most 3600000"),
    ("control.duration=0.005", "'control.duration'", "no tick would run"),
    ("control.dt=0.03", "'control.duration'", "control.dt = 0.03 s does not divide"),
])  # fmt: skip
def test_bad_values_name_their_field(override, field, says):
    with pytest.raises(ScenarioError) as err:
        load_scenario("paper-static", [override])
    assert f"field {field}" in str(err.value) and says in str(err.value)


def test_a_negative_seed_on_the_command_line_names_the_field():
    exe = Path(sys.executable).with_name("softprio")
    proc = subprocess.run([str(exe), "run", "paper-static", "--seed", "-5"], capture_output=True, text=True)
    assert proc.returncode == 2 and "field 'seed'" in proc.stderr and proc.stderr.count("\n") == 1


def test_the_package_is_typed():
    assert resources.files("softprio").joinpath("py.typed").is_file()


def test_make_demo_ends_with_the_line_that_puts_softprio_on_path():
    demo = (ROOT / "Makefile").read_text().split("\ndemo:")[1].split("\n\n")[0]
    assert demo.strip().splitlines()[-1].strip() == '@echo "to run softprio from this shell: source $(VENV)/bin/activate"'
