"""Keyword options -> the library's noise configuration (its `config.json` field names).

Every plant option the command line has is a keyword here, spelt as the field
of cpsbench's `NoiseConfig` (`sigma`, `sensor_delay`, ...). Values are checked
in Python first so that an error names the option the user typed.
"""

from __future__ import annotations

import json
import math
from numbers import Integral, Real
from typing import Any

#: Options whose value is one number per dimension (a single number broadcasts).
VECTOR_OPTIONS = ("process_noise", "obs_noise", "quantization")
#: Options whose value is one non-negative number.
SCALAR_OPTIONS = ("sigma", "sensor_dropout", "actuator_dropout", "actuator_saturation")
#: Options whose value is a whole number of steps.
INTEGER_OPTIONS = ("sensor_delay",)
#: Options whose value is a list of tables (dicts), as `--fault`, `--disturb`
#: and `--perturb` take them: the fault taxonomy, physical disturbances and
#: model mismatch (see the README's "CPS challenges").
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


def _number(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, Real):
        raise TypeError(f"{name}: expected a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ValueError(f"{name}: must be a finite number, got {x}")
    return x


def whole(name: str, v: Any, minimum: int) -> int:
    """A whole number >= `minimum` (bools and floats are refused), naming the option."""
    if isinstance(v, bool) or not isinstance(v, Integral) or v < minimum:
        raise ValueError(f"{name}: expected a whole number >= {minimum}, got {v!r}")
    return int(v)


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
            values = [v] if isinstance(v, Real) else list(v)
            out[name] = [_number(name, x) for x in values]
        elif name in SCALAR_OPTIONS:
            out[name] = _number(name, v)
        elif name in INTEGER_OPTIONS:
            out[name] = whole(name, v, 0)
        elif name in TABLE_OPTIONS:
            tables = [v] if isinstance(v, dict) else list(v)
            if not all(isinstance(t, dict) for t in tables):
                raise TypeError(f"{name}: expected a dict or a list of dicts, got {v!r}")
            out[name] = tables
        elif name == "level":
            if not isinstance(v, str):
                raise TypeError(f"level: expected a level name (str), got {v!r}")
            out[name] = v
        else:  # dropout_fallback
            if v not in ("noop", "last"):
                raise ValueError(f'{name}: expected "noop" or "last", got {v!r}')
            out[name] = v
    return json.dumps(out, allow_nan=False)


def horizon(v: Any) -> int | None:
    """Checks the `horizon` option (steps before truncation)."""
    return None if v is None else whole("horizon", v, 1)
