"""Load, override and resolve scenario files; built-in scenarios by name."""

from __future__ import annotations

import copy
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from softprio.errors import ScenarioError
from softprio.scenario.schema import Scenario
from softprio.yamlio import load_yaml

_BUILTIN = "softprio.scenario.builtin"


def builtin_names() -> list[str]:
    """Names of the scenarios shipped with softprio."""
    files = resources.files(_BUILTIN).iterdir()
    return sorted(f.name[: -len(".yaml")] for f in files if f.name.endswith(".yaml"))


def _format_error(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"]) or "<root>"
    more = f" (and {err.error_count() - 1} more)" if err.error_count() > 1 else ""
    return f"{source}: field '{loc}': {first['msg']}{more}"


def read_raw(name_or_path: str) -> tuple[dict[str, Any], str]:
    """The scenario's YAML as a dict, from a built-in name or a file path."""
    if name_or_path in builtin_names():
        text = resources.files(_BUILTIN).joinpath(f"{name_or_path}.yaml").read_text()
        source = f"built-in scenario {name_or_path!r}"
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ScenarioError(f"no built-in scenario or file named {name_or_path!r}; built-ins: {builtin_names()}")
        text = path.read_text()
        source = str(path)
    raw = load_yaml(text, source)
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: the top level must be a mapping of fields")
    return raw, source


def apply_override(raw: dict[str, Any], assignment: str) -> None:
    """Apply ``dotted.key=value`` (value parsed as YAML; list items by index: ``tasks.0.kp``)."""
    if "=" not in assignment:
        raise ScenarioError(f"--set {assignment!r}: expected key=value")
    key, _, text = assignment.partition("=")
    value = load_yaml(text, f"--set {key}")
    parts = key.strip().split(".")
    node: Any = raw
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(f"--set {key}: '{part}' is not an index of a {len(node)}-item list")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise ScenarioError(f"--set {key}: '{'.'.join(parts[:i])}' is not a mapping or list")


def load_scenario(name_or_path: str, overrides: list[str] | None = None) -> Scenario:
    """Validated scenario; errors name the file and the bad field."""
    raw, source = read_raw(name_or_path)
    raw = copy.deepcopy(raw)
    for assignment in overrides or []:
        apply_override(raw, assignment)
    return validate(raw, source)


def validate(raw: dict[str, Any], source: str = "scenario") -> Scenario:
    """A :class:`Scenario` from a dict, or a :class:`ScenarioError` naming the field."""
    try:
        return Scenario.model_validate(raw)
    except ValidationError as err:
        raise ScenarioError(_format_error(err, source)) from err


def dump(scenario: Scenario) -> str:
    """The resolved scenario as YAML (every default filled in), to copy and edit."""
    return yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False)
