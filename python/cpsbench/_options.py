"""Keyword options -> the library's noise configuration (its `config.json` field names).

Every plant option the command line has is a keyword here, spelt as the field
of cpsbench's `NoiseConfig` (`sigma`, `sensor_delay`, ...). Values are checked
in Python first so that an error names the option the user typed and the value
as they typed it: the JSON handed to Rust is an implementation detail, and its
encoder's and decoder's words (line and column positions, "not JSON
compliant", "not JSON serializable") must never reach the user.
"""

from __future__ import annotations

import json
import math
from numbers import Integral, Real
from typing import Any

import numpy as np

from . import _native

#: Options whose value is one number per dimension (a single number broadcasts).
VECTOR_OPTIONS = ("process_noise", "obs_noise", "quantization")
#: Options whose value is one non-negative number.
SCALAR_OPTIONS = ("sigma", "sensor_dropout", "actuator_dropout", "actuator_saturation")
#: Options whose value is a whole number of steps, with the largest the library takes.
INTEGER_OPTIONS = {"sensor_delay": _native.MAX_SENSOR_DELAY}
#: Options whose value is a list of tables (dicts), as `--fault`, `--disturb`
#: and `--perturb` take them: the fault taxonomy, physical disturbances and
#: model mismatch (see docs/src/how-to/faults-and-challenges.md).
TABLE_OPTIONS = ("faults", "disturbances", "perturbations")
#: Every noise and fault option, for error messages and documentation.
NOISE_OPTIONS = (
    *VECTOR_OPTIONS,
    *SCALAR_OPTIONS,
    *INTEGER_OPTIONS,
    *TABLE_OPTIONS,
    "dropout_fallback",
    "level",
)

#: The field types of each table option, as the library's `FaultSpec`,
#: `DisturbSpec` and `PerturbSpec` declare them: "int" (a whole number of
#: steps, a Rust usize), "float", "pair" (two floats) or "str". A key not listed
#: is passed on after the generic checks, and the library names it if unknown.
TABLE_FIELDS: dict[str, dict[str, str]] = {
    "faults": {
        "kind": "str", "obs": "str", "actuator": "str", "fallback": "str",
        "value": "float", "probability": "float",
        "steps": "int", "max_steps": "int", "onset": "int", "duration": "int",
    },
    "disturbances": {
        "kind": "str", "body": "str",
        "point": "pair", "impulse": "pair", "force": "pair",
        "onset": "int", "at": "int", "duration": "int",
        "angular_impulse": "float", "torque": "float", "frequency": "float", "phase": "float",
    },
    "perturbations": {
        "param": "str", "dist": "str",
        **{k: "float" for k in ("value", "scale", "low", "high", "mean", "std", "start", "rate",
                                "amplitude", "period")},
    },
}

#: The largest whole number a Rust usize field holds.
MAX_USIZE = 2**64 - 1


def _number(name: str, v: Any) -> float:
    """A finite float from a Python or NumPy number, naming the option."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, Real):
        raise TypeError(f"{name}: expected a number, got {v!r}")
    try:
        x = float(v)
    except OverflowError:
        raise ValueError(f"{name}: must be a finite number, got {v!r} (too large for a float)") from None
    if not math.isfinite(x):
        raise ValueError(f"{name}: must be a finite number, got {x}")
    return x


def whole(name: str, v: Any, minimum: int, maximum: int = MAX_USIZE) -> int:
    """A whole number in [`minimum`, `maximum`] (bools and floats are refused), naming the option."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, Integral):
        raise ValueError(f"{name}: expected a whole number >= {minimum}, got {v!r}")
    if v < minimum:
        raise ValueError(f"{name}: expected a whole number >= {minimum}, got {v!r}")
    if v > maximum:
        raise ValueError(f"{name}: must be at most {maximum}, got {v!r}")
    return int(v)


def _plain(path: str, v: Any) -> Any:
    """A table value with NumPy scalars and arrays turned into Python ones and
    every float checked finite, for a key whose type is not known here."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    elif isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(f"{path}[{i}]", x) for i, x in enumerate(v)]
    if isinstance(v, float):
        return _number(path, v)
    if isinstance(v, int) and not isinstance(v, bool) and not -(2**63) <= v <= MAX_USIZE:
        raise ValueError(f"{path}: {v} is too large (at most {MAX_USIZE})")
    if v is None or isinstance(v, (str, bool, int)):
        return v
    raise TypeError(f"{path}: expected a number, a string or a list, got {v!r}")


def _field(path: str, kind: str, v: Any) -> Any:
    """One table value of a known type, checked and converted, naming `path`."""
    if isinstance(v, np.generic):
        v = v.item()
    if kind == "int":
        return whole(path, v, 0)
    if kind == "float":
        return _number(path, v)
    if kind == "str":
        if not isinstance(v, str):
            raise TypeError(f"{path}: expected a string, got {v!r}")
        return v
    # "pair"
    if isinstance(v, (str, bytes, dict)) or not hasattr(v, "__len__") or len(v) != 2:
        raise ValueError(f"{path}: expected two numbers [x, y], got {v!r}")
    return [_number(f"{path}[{i}]", x) for i, x in enumerate(v)]


def _table(option: str, i: int, table: dict[Any, Any]) -> dict[str, Any]:
    """One fault, disturbance or perturbation table, every value checked by its path."""
    fields = TABLE_FIELDS[option]
    out = {}
    for key, v in table.items():
        if not isinstance(key, str):
            raise TypeError(f"{option}[{i}]: keys must be strings, got {key!r}")
        path = f"{option}[{i}].{key}"
        if key not in fields:
            # Passed on, so the library names it: `unknown field `x``, also when its value is None.
            out[key] = _plain(path, v)
        elif v is not None:  # None: an absent optional field, as the library's defaults have it
            out[key] = _field(path, fields[key], v)
    return out


def _tables(option: str, v: Any) -> list[dict[str, Any]]:
    if isinstance(v, dict):
        tables = [v]
    elif isinstance(v, (list, tuple)):
        tables = list(v)
    else:
        raise TypeError(f"{option}: expected a dict or a list of dicts, got {v!r}")
    if not all(isinstance(t, dict) for t in tables):
        raise TypeError(f"{option}: expected a dict or a list of dicts, got {v!r}")
    return [_table(option, i, t) for i, t in enumerate(tables)]


def _vector(name: str, v: Any) -> list[float]:
    if isinstance(v, Real) or (isinstance(v, np.ndarray) and v.ndim == 0):
        return [_number(name, v.item() if isinstance(v, np.ndarray) else v)]
    if isinstance(v, (str, bytes, dict)):
        raise TypeError(f"{name}: expected a number or a list of numbers, got {v!r}")
    try:
        values = list(v)
    except TypeError:
        raise TypeError(f"{name}: expected a number or a list of numbers, got {v!r}") from None
    if len(values) == 1:
        return [_number(name, values[0])]
    return [_number(f"{name}[{i}]", x) for i, x in enumerate(values)]


def noise_json(options: dict[str, Any]) -> str:
    """Checks the noise/fault keyword options and returns them as the JSON the Rust side reads."""
    out: dict[str, Any] = {}
    for name, v in options.items():
        if name not in NOISE_OPTIONS:
            raise TypeError(
                f"unknown option {name!r}; plant options are: backend, horizon, record, "
                + ", ".join(NOISE_OPTIONS)
            )
        if v is None:
            continue
        if name in VECTOR_OPTIONS:
            out[name] = _vector(name, v)
        elif name in SCALAR_OPTIONS:
            out[name] = _number(name, v)
        elif name in INTEGER_OPTIONS:
            out[name] = whole(name, v, 0, INTEGER_OPTIONS[name])
        elif name in TABLE_OPTIONS:
            out[name] = _tables(name, v)
        elif name == "level":
            if not isinstance(v, str):
                raise TypeError(f"level: expected a level name (str), got {v!r}")
            out[name] = v
        else:  # dropout_fallback
            if v not in ("noop", "last"):
                raise ValueError(f'{name}: expected "noop" or "last", got {v!r}')
            out[name] = v
    # Everything above is a plain, finite Python value: this cannot fail.
    return json.dumps(out, allow_nan=False)


def horizon(v: Any) -> int | None:
    """Checks the `horizon` option (steps before truncation)."""
    return None if v is None else whole("horizon", v, 1, _native.MAX_HORIZON)


def backend(v: Any) -> str:
    """Checks the `backend` option's type (the Rust side checks the name)."""
    if not isinstance(v, str):
        raise TypeError(f'backend: expected "rapier" or "reference", got {v!r}')
    return v
