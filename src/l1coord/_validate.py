"""Validation helpers shared by all constructors (internal).

Each helper raises an :mod:`l1coord.errors` exception whose message names the
argument, the expectation and the given value.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterTypeError, ShapeError, ValidationError, describe

__all__ = [
    "as_array",
    "as_square",
    "as_vector",
    "check_hurwitz",
    "check_nonsingular",
    "positive",
    "positive_int",
    "finite_float",
    "steps_per",
    "progress_callback",
]


def _shape_text(shape: tuple) -> str:
    return "a scalar" if shape == () else f"of shape {shape}"


def _ragged_detail(name: str, value, path: str = "") -> str | None:
    """Where a nested sequence stops being rectangular (``"A[1] is of shape (1,) but A[0]
    is of shape (2,)"``), or ``None`` when it is rectangular."""
    if not isinstance(value, (list, tuple)):
        return None
    shapes = []
    for k, item in enumerate(value):
        inner = _ragged_detail(name, item, f"{path}[{k}]")
        if inner is not None:
            return inner
        shapes.append(np.shape(item) if isinstance(item, (list, tuple, np.ndarray)) else ())
    for k, shp in enumerate(shapes[1:], start=1):
        if shp != shapes[0]:
            return (
                f"{name}{path}[{k}] is {_shape_text(shp)} but {name}{path}[0] is "
                f"{_shape_text(shapes[0])}"
            )
    return None


def as_array(
    name: str,
    value: ArrayLike,
    *,
    ndim: int | None = None,
    shape: tuple | None = None,
    finite: bool = True,
) -> np.ndarray:
    """Convert to a C-contiguous float64 array, checking dimensions, shape and finiteness.

    Raises
    ------
    ShapeError
        For a ragged nested sequence (rows of different lengths), a wrong number of
        dimensions or a wrong shape.
    ParameterTypeError
        For complex values (never silently made real) and values that are not numbers.
    ValidationError
        For NaN or infinite entries (unless ``finite=False``).
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        ragged = _ragged_detail(name, value)
        if ragged is not None:
            raise ShapeError(
                describe(
                    name, "a rectangular array (every row of the same length)", value, hint=ragged
                )
            ) from None
        raise ParameterTypeError(describe(name, "an array of real numbers", value)) from None
    if raw.dtype.kind == "c" or (
        raw.dtype.kind == "O"
        and any(isinstance(x, (complex, np.complexfloating)) for x in raw.flat)
    ):
        raise ParameterTypeError(
            describe(
                name,
                "an array of real numbers",
                value,
                hint="complex values are refused, not made real; pass numpy.real(...) if the "
                "imaginary part is rounding noise",
            )
        )
    if raw.dtype.kind == "O" and any(x is None for x in raw.flat):
        raise ParameterTypeError(describe(name, "an array of real numbers", value))
    try:
        arr = np.array(raw, dtype=np.float64, copy=True, order="C")
    except (TypeError, ValueError):
        raise ParameterTypeError(describe(name, "an array of real numbers", value)) from None
    if ndim is not None and arr.ndim != ndim:
        raise ShapeError(describe(name, f"an array with {ndim} dimension(s)", f"shape {arr.shape}"))
    if shape is not None:
        if len(shape) != arr.ndim or any(
            s is not None and s != a for s, a in zip(shape, arr.shape)
        ):
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise ShapeError(describe(name, f"shape {want}", f"shape {arr.shape}"))
    if finite and not np.all(np.isfinite(arr)):
        raise ValidationError(describe(name, "finite values (no NaN or inf)", value))
    arr.setflags(write=False)
    return arr


def as_square(name: str, value: ArrayLike, n: int | None = None) -> np.ndarray:
    """A square float64 matrix; a scalar becomes a 1x1 matrix."""
    arr = as_array(name, value)
    if arr.ndim < 2:
        arr = np.atleast_2d(arr)
        arr.setflags(write=False)
    if arr.ndim != 2:
        raise ShapeError(describe(name, "an array with 2 dimension(s)", f"shape {arr.shape}"))
    if arr.shape[0] != arr.shape[1]:
        raise ShapeError(describe(name, "a square matrix", f"shape {arr.shape}"))
    if n is not None and arr.shape[0] != n:
        raise ShapeError(describe(name, f"a {n}x{n} matrix", f"shape {arr.shape}"))
    return arr


def as_vector(name: str, value: ArrayLike, n: int | None = None) -> np.ndarray:
    """A float64 vector; a scalar becomes a vector of length 1."""
    arr = as_array(name, value)
    if arr.ndim == 0:
        arr = np.atleast_1d(arr)
        arr.setflags(write=False)
    if arr.ndim != 1:
        raise ShapeError(describe(name, "an array with 1 dimension(s)", f"shape {arr.shape}"))
    if n is not None and arr.shape[0] != n:
        raise ShapeError(describe(name, f"a vector of length {n}", f"length {arr.shape[0]}"))
    return arr


def check_hurwitz(name: str, mat: np.ndarray) -> None:
    """Refuse a matrix with an eigenvalue of non-negative real part."""
    eig = np.linalg.eigvals(mat)
    if np.any(eig.real >= 0):
        raise ValidationError(
            describe(
                name,
                "a Hurwitz matrix (every eigenvalue with negative real part)",
                f"eigenvalues {np.round(eig, 6).tolist()}",
            )
        )


def check_nonsingular(name: str, mat: np.ndarray, *, rcond: float = 1e-12) -> None:
    sv = np.linalg.svd(mat, compute_uv=False)
    if sv.size == 0 or sv[-1] <= rcond * max(sv[0], 1e-300):
        raise ValidationError(
            describe(name, "a nonsingular matrix", f"singular values {np.round(sv, 12).tolist()}")
        )


def finite_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterTypeError(describe(name, "a real number", value))
    out = float(value)
    if not math.isfinite(out):
        raise ValidationError(describe(name, "a finite number", value))
    return out


def positive(name: str, value: Any) -> float:
    out = finite_float(name, value)
    if out <= 0:
        raise ValidationError(describe(name, "a positive number", value))
    return out


def positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterTypeError(describe(name, "a positive integer", value))
    if value <= 0:
        raise ValidationError(describe(name, "a positive integer", value))
    return int(value)


def steps_per(name: str, period: float, h: float, *, rtol: float = 1e-9) -> int:
    """Number of steps ``h`` in ``period``; refuse a period that is not a whole multiple of h."""
    ratio = period / h
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > rtol * max(1.0, ratio):
        raise ValidationError(
            describe(
                name,
                f"an integer multiple of the integration step h={h!r}",
                period,
                hint=f"{name}/h = {ratio!r}; choose h = {name}/n for an integer n",
            )
        )
    return n


def progress_callback(name: str, value: Any) -> Callable[[int, int], None] | None:
    """``None`` or a callable ``progress(done, total)``; anything else is refused.

    Library functions report progress only through such a callback (``done`` of
    ``total`` units of work, ``0 < done <= total``); they never draw on a terminal.
    """
    if value is None or callable(value):
        return value
    raise ParameterTypeError(describe(name, "None or a callable progress(done, total)", value))
