"""Strict YAML for scenario and campaign files: one clear error instead of a silent surprise.

PyYAML's safe loader accepts duplicate keys (the last wins), anchors and aliases (a few lines can
expand into gigabytes once the data is copied: the "billion laughs"), and documents nested deeply
enough to exhaust Python's recursion limit. Scenario files need none of these, so they are errors.
"""

from __future__ import annotations

import copy
import functools
from typing import Any

import yaml
from yaml.events import AliasEvent

from softprio.errors import ScenarioError

#: Largest file accepted [bytes], deepest nesting of mappings and lists.
MAX_BYTES = 1_000_000
MAX_DEPTH = 64


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses aliases, duplicate keys and deep nesting."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):  # type: ignore[no-untyped-def]
        if self.check_event(AliasEvent):
            event = self.peek_event()
            raise ScenarioError(f"line {event.start_mark.line + 1}: YAML aliases (*name) are not accepted")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise ScenarioError(f"line {mark.line + 1}: nested more than {MAX_DEPTH} levels deep")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):  # type: ignore[no-untyped-def]
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                raise ScenarioError(f"line {key_node.start_mark.line + 1}: duplicate key {key!r}")
            seen.add(key)
        return super().construct_mapping(node, deep)


_StrictLoader.add_constructor("tag:yaml.org,2002:map", _StrictLoader.construct_mapping)  # type: ignore[arg-type]


def load_yaml(text: str, source: str) -> Any:
    """The YAML document in ``text``; a :class:`ScenarioError` naming ``source`` and the line
    for malformed YAML, duplicate keys, aliases, nesting deeper than MAX_DEPTH or more than
    MAX_BYTES of text. Each call returns its own copy: the parse of a text is kept (the pure-
    Python loader takes about 20 ms for a scenario file, which every campaign episode read
    again), never the objects handed out."""
    if len(text.encode()) > MAX_BYTES:
        raise ScenarioError(f"{source}: larger than {MAX_BYTES // 1000} kB; a scenario file is a few kB")
    try:
        return copy.deepcopy(_parse(text))
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{source}: not valid YAML: {exc}".replace("\n", " ")) from exc
    except RecursionError:
        raise ScenarioError(f"{source}: nested too deeply") from None


@functools.lru_cache(maxsize=256)
def _parse(text: str) -> Any:
    """The document in ``text`` (an error is raised, not kept: lru_cache stores returns only)."""
    return yaml.load(text, Loader=_StrictLoader)
