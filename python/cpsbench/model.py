"""The plant as a model: ``cpsbench.model(plant)`` linearises the noise-free
one-step map x' = f(x, u) at an operating point, as ``cpsbench linearize`` does.

>>> import cpsbench
>>> m = cpsbench.model("cartpole")
>>> m["A"].shape, m["B"].shape, m["controllability_rank"]
((4, 4), (4, 1), 4)
"""

from __future__ import annotations

import json
from os import PathLike
from typing import Any, Sequence

import numpy as np

from . import _native, _options

__all__ = ["model"]

_MATRICES = ("A", "B", "C", "D")


def model(
    plant: str | PathLike,
    backend: str = "rapier",
    *,
    state: Sequence[float] | None = None,
    input: Sequence[float] | None = None,
    q: Sequence[float] | None = None,
    r: Sequence[float] | None = None,
) -> dict[str, Any]:
    """The plant linearised at ``state``/``input`` (default: its ``[control.lqr]``
    equilibrium and levels, else zeros), discrete-time at its ``dt``.

    Returns a dict: ``A``, ``B``, ``C``, ``D`` (numpy float64 arrays; A = ∂f/∂x,
    B = ∂f/∂u for u the actuator levels before bias, C = ∂h/∂x of the
    observation functions, D = 0), ``states``/``inputs``/``outputs`` (names),
    ``x``/``u`` (the operating point), ``dt``, ``controllability_rank``,
    ``observability_rank``, ``open_loop_eigenvalues`` (complex array) and
    ``lqr`` (``K``, ``closed_loop_eigenvalues``, ``q``, ``r``; None without
    weights) and ``continuous`` (``A``, ``B`` of ẋ = A_c x + B_c u where the
    backend integrates a known ODE, e.g. the reference CartPole; else None):
    the same numbers as ``cpsbench linearize --json``.
    """
    as_list = lambda v: None if v is None else [float(x) for x in v]  # noqa: E731
    raw = json.loads(
        _native.linearize(
            str(plant), _options.backend(backend), as_list(state), as_list(input), as_list(q), as_list(r)
        )
    )
    for k in _MATRICES:
        n_cols = len(raw["inputs"]) if k in ("B", "D") else len(raw["states"])
        raw[k] = np.array(raw[k], dtype=np.float64).reshape(len(raw[k]), n_cols)
    if raw["continuous"] is not None:
        raw["continuous"] = {k: np.array(v, dtype=np.float64) for k, v in raw["continuous"].items()}
    eig = lambda v: np.array([complex(a, b) for a, b in v])  # noqa: E731
    raw["open_loop_eigenvalues"] = eig(raw["open_loop_eigenvalues"])
    if raw["lqr"] is not None:
        raw["lqr"]["K"] = np.array(raw["lqr"]["K"], dtype=np.float64)
        raw["lqr"]["closed_loop_eigenvalues"] = eig(raw["lqr"]["closed_loop_eigenvalues"])
    return raw
