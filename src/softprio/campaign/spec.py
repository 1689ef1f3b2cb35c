"""Campaign specification (YAML): a base scenario, what varies and how, the methods to
compare, the number of episodes, and what counts as success."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from softprio.errors import ScenarioError
from softprio.learning import LearningBudget
from softprio.yamlio import load_yaml

_BUILTIN = "softprio.campaign.builtin"


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Uniform(Strict):
    """Uniform on [low, high] (scalars, or vectors drawn component-wise)."""

    type: Literal["uniform"]
    low: float | list[float]
    high: float | list[float]


class Normal(Strict):
    """mean + N(0, std²) (scalars or vectors, component-wise)."""

    type: Literal["normal"]
    mean: float | list[float]
    std: float | list[float]


class Choice(Strict):
    """One of the values, uniformly."""

    type: Literal["choice"]
    values: list[Any] = Field(min_length=1, max_length=1000)


class NearSegment(Strict):
    """A point near a segment [m]: p = a + s (b − a) + r·u, with s uniform on [s_low, s_high]
    and u uniform in the unit ball (e.g. an obstacle within ``radius`` of a straight path)."""

    type: Literal["near_segment"]
    start: Annotated[list[float], Field(min_length=3, max_length=3)]
    end: Annotated[list[float], Field(min_length=3, max_length=3)]
    s_low: float = Field(0.0, ge=0, le=1)
    s_high: float = Field(1.0, ge=0, le=1)
    radius: float = Field(ge=0, description="[m]")


Distribution = Annotated[Union[Uniform, Normal, Choice, NearSegment], Field(discriminator="type")]


class MethodSpec(Strict):
    """A method: the base scenario (or another scenario) with overrides (``key=value``).

    With ``learn``, the method is the offline-learned baseline: before any episode, CMA-ES learns
    α(t) on the method's scenario as it is before the draws (the nominal scene: base, the
    campaign's and the method's overrides), once per campaign folder; every episode then replays
    those weights (``tuner.method=learned``) on its own random scene."""

    scenario: str | None = None
    set: list[str] = []
    learn: LearningBudget | None = None


class SuccessSpec(Strict):
    """An episode succeeds when no clearance is violated beyond ``max_violation_m`` and, at
    the end, every position error ≤ ``position_m`` and every alignment error ≤ ``alignment``."""

    max_violation_m: float = Field(1e-3, ge=0)
    position_m: float = Field(5e-3, gt=0)
    alignment: float = Field(0.02, gt=0)


class CampaignSpec(Strict):
    name: str
    description: str = ""
    base: str
    episodes: int = Field(20, ge=1, le=100_000)
    seed: int = 0
    duration: float | None = Field(None, gt=0, description="episode length [s] (default: the scenario's)")
    set: list[str] = Field([], description="overrides applied to every method's scenario before the draws")
    vary: dict[str, Distribution] = {}
    methods: dict[str, MethodSpec] = Field(min_length=1)
    success: SuccessSpec = SuccessSpec()


def builtin_campaigns() -> list[str]:
    """Names of the campaigns shipped with softprio."""
    return sorted(f.name[:-5] for f in resources.files(_BUILTIN).iterdir() if f.name.endswith(".yaml"))


def load_campaign(name_or_path: str) -> CampaignSpec:
    """A validated campaign; errors name the file and the bad field."""
    if name_or_path in builtin_campaigns():
        text, source = resources.files(_BUILTIN).joinpath(f"{name_or_path}.yaml").read_text(), name_or_path
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ScenarioError(
                f"no built-in campaign or file named {name_or_path!r}; built-ins: {builtin_campaigns()}"
            )
        text, source = path.read_text(), str(path)
    raw = load_yaml(text, source)
    try:
        return CampaignSpec.model_validate(raw)
    except ValidationError as err:
        first = err.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        raise ScenarioError(f"{source}: field '{loc}': {first['msg']}") from err


def select_methods(spec: CampaignSpec, names: list[str]) -> CampaignSpec:
    """The campaign with only the named methods (in the spec's order); raises
    :class:`ScenarioError` naming an unknown one and the spec's methods."""
    unknown = [n for n in names if n not in spec.methods]
    if unknown:
        raise ScenarioError(f"campaign {spec.name!r} has no method {unknown[0]!r}; its methods: {list(spec.methods)}")
    return spec.model_copy(update={"methods": {m: d for m, d in spec.methods.items() if m in names}})


def episode_seed(spec: CampaignSpec, episode: int) -> int:
    """The episode's own seed, derived from the campaign seed (independent of workers)."""
    return int(np.random.SeedSequence([spec.seed, episode]).generate_state(1)[0])


def sample(dist: Distribution, rng: np.random.Generator) -> Any:
    """One draw, as plain Python data (YAML-ready)."""
    if isinstance(dist, Choice):
        return dist.values[int(rng.integers(len(dist.values)))]
    if isinstance(dist, NearSegment):
        a, b = np.asarray(dist.start, dtype=float), np.asarray(dist.end, dtype=float)
        along = rng.uniform(dist.s_low, dist.s_high)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        r = dist.radius * rng.uniform() ** (1.0 / 3.0)  # uniform in the ball
        return (a + along * (b - a) + r * direction).tolist()
    if isinstance(dist, Uniform):
        value = rng.uniform(np.asarray(dist.low, dtype=float), np.asarray(dist.high, dtype=float))
    else:
        value = np.asarray(dist.mean, dtype=float) + rng.normal(0.0, 1.0, np.shape(dist.mean)) * np.asarray(dist.std)
    return value.tolist() if np.ndim(value) else float(value)


def episode_overrides(spec: CampaignSpec, episode: int, method: str, out: Path | None = None) -> tuple[str, list[str]]:
    """Scenario and ``--set`` overrides of one (episode, method): the same draws for every
    method of an episode, so methods are compared on identical scenes. A learned method
    replays the weights learned into the campaign folder ``out``."""
    rng = np.random.default_rng(episode_seed(spec, episode))
    draws = [f"{key}={json.dumps(sample(d, rng))}" for key, d in spec.vary.items()]  # JSON is valid YAML
    m = spec.methods[method]
    overrides = [*spec.set, *draws, f"seed={episode_seed(spec, episode) % 2**31}", *m.set]
    if spec.duration is not None:
        overrides.append(f"control.duration={spec.duration}")
    if m.learn is not None:
        if out is None:
            raise ValueError(f"method {method!r} replays learned weights: episode_overrides needs the campaign folder")
        overrides += ["tuner.method=learned", f"tuner.weights_file={learned_weights(out, method)}"]
    return m.scenario or spec.base, overrides


def training_overrides(spec: CampaignSpec, method: str) -> tuple[str, list[str]]:
    """Scenario and overrides of the nominal scene a learned method is trained on: no draws."""
    m = spec.methods[method]
    overrides = [*spec.set, *m.set, "tuner.method=fixed"]
    if spec.duration is not None:
        overrides.append(f"control.duration={spec.duration}")
    return m.scenario or spec.base, overrides


def learned_weights(out: Path, method: str) -> Path:
    """Where a campaign keeps the weights a learned method replays."""
    return Path(out).resolve() / "learned" / method / "weights.json"
