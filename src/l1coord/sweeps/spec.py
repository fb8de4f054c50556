"""Sweep specifications: a scenario, a grid over its parameters, and seeds.

A sweep runs ``run(spec, seed)`` of one registered scenario at every point of
a grid (the Cartesian product of the values given per parameter) and for
every seed of a Monte Carlo sample over the scenario's declared uncertain
parameters.

Seeds
-----
``seeds=n`` with ``base_seed=b`` gives the run seeds
``s_i = SeedSequence(b).spawn(n)[i].generate_state(1, uint64)[0] >> 1``
(``i = 0 .. n-1``): independent streams, reproducible from ``b``, and the
first ``n`` seeds of a larger sweep are the seeds of a smaller one.  Each
``s_i`` is an ordinary scenario seed (``l1coord run ID --seed s_i`` repeats
that run).  ``seeds=0`` or ``nominal=True`` runs the nominal plant
(``seed=None``) once per grid point; the ``seed`` coordinate is then ``-1``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from .._config import read_toml, shown, table
from ..errors import (
    ConfigError,
    ParameterTypeError,
    UnknownNameError,
    ValidationError,
    describe,
    did_you_mean,
)

if TYPE_CHECKING:
    from ..scenarios.spec import ScenarioSpec

__all__ = [
    "SweepSpec",
    "GridPoint",
    "sweep_seeds",
    "point_key",
    "parse_grid_values",
    "load_sweep_config",
    "NOMINAL_SEED",
]

#: Value of the ``seed`` coordinate for the nominal run (``seed=None``).
NOMINAL_SEED = -1


def sweep_seeds(n: int, base_seed: int = 0) -> list[int]:
    """The run seeds of a Monte Carlo sweep.

    Parameters
    ----------
    n : int
        Number of seeds (``n >= 0``).
    base_seed : int
        Entropy of the parent ``numpy.random.SeedSequence``.

    Returns
    -------
    list of int
        ``SeedSequence(base_seed).spawn(n)[i].generate_state(1, uint64)[0] >> 1``,
        non-negative 63-bit integers, distinct; a prefix of the list for any
        larger ``n``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ParameterTypeError(describe("seeds", "a non-negative integer", n))
    if isinstance(base_seed, bool) or not isinstance(base_seed, (int, np.integer)) or base_seed < 0:
        raise ParameterTypeError(describe("base_seed", "a non-negative integer", base_seed))
    children = np.random.SeedSequence(int(base_seed)).spawn(int(n))
    seeds = [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)) for c in children]
    if len(set(seeds)) != len(seeds):  # 63-bit draws: practically never
        raise ValidationError(
            describe(
                "base_seed",
                "a base seed whose streams give distinct run seeds",
                base_seed,
                hint="choose another base seed",
            )
        )
    return seeds


def _canonical(value: Any) -> Any:
    if isinstance(value, tuple):
        return [float(v) for v in value]
    if isinstance(value, float):
        return repr(value)  # exact and independent of JSON float formatting
    return value


def point_key(scenario_id: str, values: Mapping[str, Any], seed: int | None) -> str:
    """Hash of ``(scenario, every parameter value, seed)``: the name of a stored run.

    Parameters
    ----------
    scenario_id : str
    values : mapping
        The full parameter values of the run (the spec's ``values``).
    seed : int or None

    Returns
    -------
    str
        32 hexadecimal digits of a SHA-256.
    """
    doc = {
        "scenario": scenario_id,
        "seed": seed,
        "values": {k: _canonical(values[k]) for k in sorted(values)},
    }
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def parse_grid_values(name: str, text: str, kind: str) -> list[str]:
    """Split a command-line grid ``"1e-3,1e-4"`` into values.

    Values are separated by commas; for a parameter of kind ``"floats"``
    (a tuple such as ``b_m``) values are separated by semicolons and each
    value's numbers by commas (``"1,5;-1,5"``).
    """
    sep = ";" if kind == "floats" else ","
    items = [v.strip() for v in text.split(sep)]
    if not text.strip() or any(not v for v in items):
        raise ConfigError(
            f"argument --grid {name}: expected values separated by {sep!r}, got {text!r}"
        )
    return items


@dataclass(frozen=True)
class GridPoint:
    """One point of a sweep grid.

    Attributes
    ----------
    index : tuple of int
        Position along each grid axis.
    values : mapping of str to object
        The grid parameters' values at this point (parsed).
    """

    index: tuple[int, ...]
    values: Mapping[str, Any]


def _axis_label(value: Any) -> Any:
    """Coordinate value of a grid value (tuples become text such as ``"1.0,5.0"``)."""
    if isinstance(value, tuple):
        return ",".join(repr(float(v)) for v in value)
    return value


@dataclass(frozen=True)
class SweepSpec:
    """A parameter sweep and Monte Carlo study of one scenario.

    Parameters
    ----------
    scenario : str
        Registered scenario id (see :func:`l1coord.scenarios.ids`).
    grid : mapping of str to sequence
        Parameter name -> values; the sweep runs the Cartesian product, the
        first axis varying slowest.  Values are parsed like ``--set`` values.
        May be empty (one point).
    seeds : int
        Number of Monte Carlo seeds per grid point (see the module docstring);
        ``0`` runs the nominal plant once per point.
    base_seed : int
        Base of the seed streams.
    nominal : bool
        Run the nominal plant (``seed=None``) once per point, whatever ``seeds``.
    params : mapping of str to object
        Fixed overrides applied at every point (like ``--set``).

    Raises
    ------
    UnknownNameError
        Unknown scenario or parameter (with "did you mean").
    ValidationError, ParameterTypeError
        Bad values, an empty or repeated axis, a parameter both in ``grid``
        and ``params``, or a grid over an uncertain parameter that the seeds
        would overwrite.
    """

    scenario: str
    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    seeds: int = 0
    base_seed: int = 0
    nominal: bool = False
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        from .. import scenarios

        if not isinstance(self.scenario, str):
            raise ParameterTypeError(describe("scenario", "a scenario id (str)", self.scenario))
        base = scenarios.get(self.scenario)
        if not isinstance(self.grid, Mapping):
            raise ParameterTypeError(
                describe("grid", "a mapping of parameter name to values", self.grid)
            )
        if not isinstance(self.params, Mapping):
            raise ParameterTypeError(
                describe("params", "a mapping of parameter name to value", self.params)
            )
        if not isinstance(self.nominal, bool):
            raise ParameterTypeError(describe("nominal", "a bool", self.nominal))
        sweep_seeds(self.seeds, self.base_seed)  # validates both (cheap)
        for key in list(self.grid) + list(self.params):
            if key not in base.params:
                raise UnknownNameError(
                    f"scenario {base.id!r} has no parameter {shown(key)}"
                    f"{did_you_mean(key, base.params)}; parameters: "
                    f"{sorted(base.params)}"
                )
        both = sorted(set(self.grid) & set(self.params))
        if both:
            raise ValidationError(
                describe(
                    "params",
                    "parameters not also on the grid",
                    both,
                    hint="give each either as --grid or --set",
                )
            )
        from ..scenarios.spec import parse_value

        grid = {}
        for key, vals in self.grid.items():
            if isinstance(vals, (str, bytes)) or not isinstance(vals, Sequence):
                raise ParameterTypeError(describe(f"grid[{key!r}]", "a sequence of values", vals))
            parsed = tuple(parse_value(key, base.params[key], v) for v in vals)
            if not parsed:
                raise ValidationError(describe(f"grid[{key!r}]", "at least one value", vals))
            labels = [_axis_label(v) for v in parsed]
            if len(set(labels)) != len(labels):
                raise ValidationError(describe(f"grid[{key!r}]", "distinct values", vals))
            grid[key] = parsed
        uncertain = {u.name for u in base.uncertain}
        if self.n_seeds_effective and self.seed_list()[0] is not None:
            drawn = sorted(set(grid) & uncertain)
            if drawn:
                raise ValidationError(
                    describe(
                        "grid",
                        "no parameter that the seeds draw at random",
                        drawn,
                        hint=f"{', '.join(drawn)} {'is' if len(drawn) == 1 else 'are'} uncertain "
                        "in this scenario and each seed draws it; sweep it with --nominal "
                        "or --seeds 0",
                    )
                )
        object.__setattr__(self, "grid", MappingProxyType(grid))
        base.replace(**self.params)  # validates the fixed overrides
        object.__setattr__(
            self,
            "params",
            MappingProxyType({k: base.replace(**self.params).values[k] for k in self.params}),
        )

    @property
    def nominal_only(self) -> bool:
        """True when every point runs the nominal plant once (``seed=None``)."""
        return self.nominal or self.seeds == 0

    @property
    def n_seeds_effective(self) -> int:
        """Runs per grid point."""
        return 1 if self.nominal_only else int(self.seeds)

    def seed_list(self) -> list[int | None]:
        """The seeds run at every point: ``[None]`` or :func:`sweep_seeds`."""
        if self.nominal_only:
            return [None]
        return sweep_seeds(self.seeds, self.base_seed)

    def seed_coordinate(self) -> np.ndarray:
        """The ``seed`` coordinate of the result (``-1`` for the nominal run)."""
        return np.array(
            [NOMINAL_SEED if s is None else s for s in self.seed_list()], dtype=np.int64
        )

    def axes(self) -> dict[str, list[Any]]:
        """Grid axes: name -> coordinate values (tuples as text)."""
        return {k: [_axis_label(v) for v in vals] for k, vals in self.grid.items()}

    def points(self) -> list[GridPoint]:
        """Every grid point, the first axis varying slowest."""
        names = list(self.grid)
        ranges = [range(len(self.grid[k])) for k in names]
        return [
            GridPoint(
                index=idx, values=MappingProxyType({k: self.grid[k][i] for k, i in zip(names, idx)})
            )
            for idx in itertools.product(*ranges)
        ]

    def scenario_spec(self, point: GridPoint) -> ScenarioSpec:
        """The scenario spec run at ``point`` (fixed overrides, then the grid values)."""
        from .. import scenarios

        return scenarios.make(self.scenario, **{**self.params, **point.values})

    def n_runs(self) -> int:
        """Number of runs: grid points times seeds."""
        return len(self.points()) * self.n_seeds_effective

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (stored in the result's attributes)."""
        return {
            "scenario": self.scenario,
            "grid": self.axes(),
            "seeds": self.seeds,
            "base_seed": self.base_seed,
            "nominal": self.nominal_only,
            "params": {k: _axis_label(v) for k, v in self.params.items()},
        }


def load_sweep_config(path: str | pathlib.Path) -> dict[str, Any]:
    """Read a sweep's TOML file.

    Keys: ``scenario`` (str), ``seeds`` (int), ``base_seed`` (int), ``nominal``
    (bool), a ``[grid]`` table of parameter -> list of values (a single value is
    one value), and a ``[params]`` table of fixed overrides.

    Returns
    -------
    dict
        The keyword arguments of :class:`SweepSpec` found in the file.

    Raises
    ------
    ConfigError
        Unreadable file, invalid TOML, or an unknown key or a value of the wrong
        type (the message names the file and the key).
    """
    data = read_toml(path)
    known = {
        "scenario": str,
        "seeds": int,
        "base_seed": int,
        "nominal": bool,
        "grid": dict,
        "params": dict,
    }
    out: dict[str, Any] = {}
    for key, val in data.items():
        if key not in known:
            raise ConfigError(
                f"config file {str(path)!r}: unknown key {shown(key)}"
                f"{did_you_mean(key, known)}; known: {', '.join(known)}"
            )
        typ = known[key]
        if typ is dict:
            val = table(path, key, val)
        if not isinstance(val, typ) or (typ is int and isinstance(val, bool)):
            raise ConfigError(
                f"config file {str(path)!r}: key {key!r}: expected {typ.__name__}, got {shown(val)}"
            )
        out[key] = val
    if "grid" in out:
        out["grid"] = {k: (list(v) if isinstance(v, list) else [v]) for k, v in out["grid"].items()}
    return out
