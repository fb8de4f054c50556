"""Scenario specifications and the explicit registry.

A scenario is data plus a pure function: a frozen :class:`ScenarioSpec` that
cites the chapter, figures and equations it reproduces, declares its
parameters (with types, defaults and which values are our own choices), its
uncertain parameters for Monte Carlo studies, and the outputs it writes; and a
``runner(spec, seed) -> ScenarioOutcome``.  ``run(spec, seed)`` is all a
distributed executor needs.  A runner that also takes a keyword ``progress``
receives the callback given to :func:`run` (``progress(done, total)``, for
front ends such as the command line; ``None`` by default, and the library
itself never draws progress bars).

Seeds: ``seed=None`` runs the nominal values (the dissertation's); an integer
seed draws every declared uncertain parameter from its distribution through
``numpy.random.SeedSequence(seed)``, so the same seed gives bit-identical runs.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .._config import shown
from .._validate import progress_callback
from ..errors import ParameterTypeError, UnknownNameError, ValidationError, describe, did_you_mean

__all__ = [
    "Param",
    "UncertainParameter",
    "ScenarioSpec",
    "ScenarioOutcome",
    "register",
    "declare",
    "make",
    "get",
    "ids",
    "run",
    "parse_value",
]


@dataclass(frozen=True)
class Param:
    """One scenario parameter.

    Parameters
    ----------
    default : object
        Default value (``None`` allowed where documented).
    kind : {"float", "int", "str", "bool", "floats"}
        Type of the value; ``"floats"`` is a tuple of floats.
    doc : str
        What it means, with units.
    choices : tuple of str, optional
        Allowed values of a ``"str"`` parameter.
    our_choice : bool
        True when the value is ours, not the dissertation's (shown in reports).
    """

    default: Any
    kind: str
    doc: str
    choices: tuple[str, ...] | None = None
    our_choice: bool = False

    def __post_init__(self):
        if self.kind not in ("float", "int", "str", "bool", "floats"):
            raise ValidationError(describe("kind", "float, int, str, bool or floats", self.kind))


def parse_value(name: str, param: Param, value: Any) -> Any:
    """Coerce ``value`` (possibly a command-line string) to the type of ``param``."""
    if value is None:
        if param.default is None:
            return None
        raise ParameterTypeError(describe(name, f"a {param.kind} value", value))
    kind = param.kind
    try:
        if kind == "float":
            if isinstance(value, bool):
                raise TypeError
            if isinstance(value, str) and value.strip().lower() in ("none", "default", ""):
                if param.default is None:
                    return None
            out = float(value)
            if not math.isfinite(out):
                raise ValidationError(describe(name, "a finite number", value))
            return out
        if kind == "int":
            if isinstance(value, bool):
                raise TypeError
            if isinstance(value, float) and not value.is_integer():
                raise TypeError
            return int(value)
        if kind == "bool":
            if isinstance(value, bool):
                return value
            text = str(value).strip().lower()
            if text in ("1", "true", "yes", "on"):
                return True
            if text in ("0", "false", "no", "off"):
                return False
            raise TypeError
        if kind == "floats":
            if isinstance(value, str):
                items = [v for v in value.replace("(", "").replace(")", "").split(",") if v.strip()]
            else:
                items = list(value) if np.ndim(value) else [value]
            out = tuple(float(v) for v in items)
            if not out or not all(math.isfinite(v) for v in out):
                raise ValidationError(describe(name, "finite numbers", value))
            return out
        text = str(value)
        if param.choices is not None and text not in param.choices:
            raise ValidationError(
                describe(
                    name,
                    f"one of {list(param.choices)}",
                    value,
                    hint=did_you_mean(text, param.choices).lstrip("; ") or None,
                )
            )
        return text
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ValidationError):
            raise
        raise ParameterTypeError(describe(name, f"a value of type {kind}", value)) from None


@dataclass(frozen=True)
class UncertainParameter:
    """A parameter drawn at random in Monte Carlo runs.

    ``distribution="uniform"`` draws from ``[low, high]``; ``"normal"`` from a
    normal with mean ``low`` and standard deviation ``high``.
    """

    name: str
    distribution: str
    low: float
    high: float
    doc: str = ""

    def __post_init__(self):
        if self.distribution not in ("uniform", "normal"):
            raise ValidationError(
                describe("distribution", "'uniform' or 'normal'", self.distribution)
            )
        if self.distribution == "uniform" and not self.low <= self.high:
            raise ValidationError(describe("high", f"at least low={self.low}", self.high))

    def sample(self, rng: np.random.Generator) -> float:
        if self.distribution == "uniform":
            return float(rng.uniform(self.low, self.high))
        return float(rng.normal(self.low, self.high))


@dataclass(frozen=True)
class ScenarioOutcome:
    """What a scenario run produces; written to disk by :func:`l1coord.scenarios.write_outputs`.

    Attributes
    ----------
    spec, seed
        The spec and seed that produced it.
    dataset : xarray.Dataset
        Saved as ``result.nc``.
    metrics : dict
        Saved in ``metrics.json`` (with status, spec, seed, versions, timing).
    status : str
        ``"success"``, ``"diverged"``, ``"collision"`` or ``"failed"``.
    message : str
        Why it failed, where and when; empty on success.
    timing : dict
        ``compile_s`` and ``simulate_s``.
    extra : dict
        Scenario-specific objects the figure function needs.
    """

    spec: ScenarioSpec
    seed: int | None
    dataset: Any
    metrics: dict
    status: str = "success"
    message: str = ""
    timing: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ScenarioSpec:
    """A named, runnable scenario.

    Attributes
    ----------
    id, title : str
    chapter : str
        Chapter (and section) of the dissertation.
    figures : tuple of str
        Figures it reproduces.
    equations : tuple of str
        Equations it implements.
    reproduces : str
        One sentence: what the run shows.
    params : mapping of str to Param
        Declared parameters; ``values`` holds the current ones.
    values : mapping of str to object
        Current parameter values (defaults overridden by :func:`make`).
    uncertain : tuple of UncertainParameter
        Parameters drawn in Monte Carlo runs (names are keys of ``params``).
    outputs : tuple of str
        Files written under the output directory.
    runner : callable
        ``runner(spec, seed) -> ScenarioOutcome``; a runner that also takes a
        keyword ``progress`` receives the callback given to :func:`run`.
    plotter : callable
        ``plotter(outcome, figures_dir) -> list of paths``.
    checks : callable, optional
        ``checks(outcome) -> list of (description, measured, passed)``: the
        expected properties of the run.
    batch_runner : callable, optional
        ``batch_runner(spec, seeds, threads=None) -> list of ScenarioOutcome``:
        the runs of several seeds in one parallel compiled loop, equal run by
        run to ``runner``.  Sweeps use it where it exists.
    notes : tuple of str
        Interpretation notes shown in docs and reports.
    quick : mapping of str to object
        Overrides for a small run (shorter horizon, fewer agents) used by the
        registry's conformance tests and ``l1coord reproduce --quick``.
    """

    id: str
    title: str
    chapter: str
    figures: tuple[str, ...]
    equations: tuple[str, ...]
    reproduces: str
    params: Mapping[str, Param]
    runner: Callable[[ScenarioSpec, int | None], ScenarioOutcome]
    plotter: Callable
    outputs: tuple[str, ...] = ("result.nc", "metrics.json")
    uncertain: tuple[UncertainParameter, ...] = ()
    checks: Callable | None = None
    batch_runner: Callable | None = None
    notes: tuple[str, ...] = ()
    quick: Mapping[str, Any] = field(default_factory=dict)
    values: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))
        vals = {k: p.default for k, p in self.params.items()}
        for key, val in dict(self.values).items():
            if key not in self.params:
                raise UnknownNameError(
                    f"scenario {self.id!r} has no parameter {shown(key)}"
                    f"{did_you_mean(key, self.params)}; parameters: "
                    f"{sorted(self.params)}"
                )
            vals[key] = parse_value(key, self.params[key], val)
        object.__setattr__(self, "values", MappingProxyType(vals))
        for u in self.uncertain:
            if u.name not in self.params:
                raise ValidationError(describe("uncertain", "names of declared parameters", u.name))
        for key in self.quick:
            if key not in self.params:
                raise ValidationError(describe("quick", "names of declared parameters", key))
        object.__setattr__(self, "quick", MappingProxyType(dict(self.quick)))

    def quick_spec(self) -> ScenarioSpec:
        """This spec with its ``quick`` overrides applied (a small, fast run)."""
        return self.replace(**self.quick)

    def __getitem__(self, key: str) -> Any:
        try:
            return self.values[key]
        except KeyError:
            raise UnknownNameError(
                f"scenario {self.id!r} has no parameter {shown(key)}"
                f"{did_you_mean(key, self.values)}"
            ) from None

    def replace(self, **overrides: Any) -> ScenarioSpec:
        """A copy with parameter values overridden (unknown keys are errors)."""
        return dataclasses.replace(self, values={**self.values, **overrides})

    def sampled_values(self, seed: int | None) -> dict[str, Any]:
        """Parameter values of a run: nominal for ``seed=None``, else Monte Carlo draws."""
        vals = dict(self.values)
        if seed is None or not self.uncertain:
            return vals
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ParameterTypeError(describe("seed", "a non-negative integer or None", seed))
        rng = np.random.default_rng(np.random.SeedSequence(int(seed)))
        for u in self.uncertain:
            vals[u.name] = u.sample(rng)
        return vals

    def describe(self) -> dict[str, Any]:
        """JSON-ready description: citation, parameter values and which are our choices."""
        return {
            "id": self.id,
            "title": self.title,
            "chapter": self.chapter,
            "figures": list(self.figures),
            "equations": list(self.equations),
            "reproduces": self.reproduces,
            "parameters": {
                k: (list(v) if isinstance(v, tuple) else v) for k, v in self.values.items()
            },
            "our_choice": sorted(k for k, p in self.params.items() if p.our_choice),
            "uncertain": [dataclasses.asdict(u) for u in self.uncertain],
            "notes": list(self.notes),
        }


class _Registry(dict):
    """Specs by id; a scenario declared with :func:`declare` is imported on first lookup."""

    def __missing__(self, scenario_id: str) -> ScenarioSpec:
        where = _DECLARED.get(scenario_id)
        if where is None:
            raise KeyError(scenario_id)
        spec = getattr(importlib.import_module(where[0]), where[1])
        if not isinstance(spec, ScenarioSpec) or spec.id != scenario_id:
            raise ValidationError(
                describe(
                    f"{where[0]}.{where[1]}",
                    f"the ScenarioSpec of {scenario_id!r}",
                    getattr(spec, "id", type(spec).__name__),
                )
            )
        dict.__setitem__(self, scenario_id, spec)
        return spec


_REGISTRY: dict[str, ScenarioSpec] = _Registry()
_DECLARED: dict[str, tuple[str, str]] = {}  # id -> (module, attribute)
_ORDER: dict[str, None] = {}  # every id, in registration order


def declare(scenario_id: str, module: str, attribute: str) -> None:
    """Register the scenario ``scenario_id`` by where its spec is defined.

    The module is imported when the scenario is first looked up (:func:`get`),
    so listing ids or running one scenario does not import every scenario's
    dependencies.
    """
    if scenario_id in _DECLARED and _DECLARED[scenario_id] != (module, attribute):
        raise ValidationError(
            describe("scenario_id", f"a new scenario id ({scenario_id!r} is taken)", scenario_id)
        )
    _DECLARED[scenario_id] = (module, attribute)
    _ORDER.setdefault(scenario_id)


def register(spec: ScenarioSpec) -> ScenarioSpec:
    """Add a scenario to the registry (an id can be registered once)."""
    if not isinstance(spec, ScenarioSpec):
        raise ParameterTypeError(describe("spec", "a ScenarioSpec", spec))
    taken = spec.id in _REGISTRY or spec.id in _DECLARED
    if taken and _REGISTRY[spec.id] is not spec:
        raise ValidationError(
            describe("spec", f"a new scenario id ({spec.id!r} is taken)", spec.id)
        )
    _REGISTRY[spec.id] = spec
    _ORDER.setdefault(spec.id)
    return spec


def ids() -> list[str]:
    """Registered scenario ids, in registration order."""
    return [*_ORDER, *(k for k in _REGISTRY if k not in _ORDER)]


def get(scenario_id: str) -> ScenarioSpec:
    """The registered spec ``scenario_id`` (with "did you mean" for unknown ids)."""
    try:
        return _REGISTRY[scenario_id]
    except KeyError:
        known = ids()
        raise UnknownNameError(
            f"unknown scenario {shown(scenario_id)}"
            f"{did_you_mean(scenario_id, known)}; "
            f"known: {', '.join(known)}"
        ) from None


def make(scenario_id: str, **overrides: Any) -> ScenarioSpec:
    """The spec ``scenario_id`` with parameters overridden; unknown keys are errors."""
    return get(scenario_id).replace(**overrides)


def _takes_progress(runner) -> bool:
    try:
        params = inspect.signature(runner).parameters
    except (TypeError, ValueError):
        return False
    p = params.get("progress")
    return p is not None and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)


def run(
    spec: ScenarioSpec,
    seed: int | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> ScenarioOutcome:
    """Run a scenario: a pure function of ``(spec, seed)``.

    Parameters
    ----------
    spec : ScenarioSpec
    seed : int, optional
        ``None``: the nominal values; an integer draws the uncertain parameters.
    progress : callable, optional
        ``progress(done, total)``, passed on to a runner that takes a keyword
        ``progress`` (the built-in simulations do; the callback sees each
        chunk of simulated steps).  ``None`` (default): silent.
    """
    if not isinstance(spec, ScenarioSpec):
        raise ParameterTypeError(describe("spec", "a ScenarioSpec (see make())", spec))
    progress = progress_callback("progress", progress)
    if progress is not None and _takes_progress(spec.runner):
        return spec.runner(spec, seed, progress=progress)
    return spec.runner(spec, seed)
