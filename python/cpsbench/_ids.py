"""Gymnasium ids to plant names."""

from __future__ import annotations

from os import PathLike


def plant_of(id_or_plant: str | PathLike) -> str:
    """The plant of a Gymnasium id (``cpsbench/CartPole-v1``, or ``CartPole-v1``),
    a plant name or a plant ``.toml`` path (returned as given)."""
    from . import ids

    name = str(id_or_plant)
    known = ids()
    if name in known:
        return known[name]
    if f"cpsbench/{name}" in known:
        return known[f"cpsbench/{name}"]
    if name.startswith("cpsbench/"):
        raise ValueError(f"{name} is not a cpsbench id; the ids are {', '.join(sorted(known))}")
    return name
