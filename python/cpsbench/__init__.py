"""cpsbench: rigid-body CPS plants (rapier2d) as Gymnasium environments.

>>> import gymnasium, cpsbench
>>> env = gymnasium.make("cpsbench/CartPole-v1", sigma=0.05)
>>> obs, info = env.reset(seed=0)

Importing the package registers every built-in plant as ``cpsbench/<Id>``
(``cpsbench.ids()`` lists them); :func:`make` and :func:`make_vec` also take a
path to your own plant ``.toml`` file.
"""

from __future__ import annotations

import gymnasium

from . import _native
from ._native import __version__, builtin_plants, episode_seed, plant_info
from .env import CpsbenchEnv, InvalidAction, make
from .model import model
from .score import Evaluation, evaluate, matrix_eval_seed, score
from .vector import CpsbenchVectorEnv, make_vec

__all__ = [
    "CpsbenchEnv",
    "CpsbenchVectorEnv",
    "Evaluation",
    "InvalidAction",
    "__version__",
    "builtin_plants",
    "episode_seed",
    "evaluate",
    "ids",
    "make",
    "make_vec",
    "matrix_eval_seed",
    "model",
    "plant_info",
    "score",
]


def ids() -> dict[str, str]:
    """Gymnasium id (``cpsbench/CartPole-v1``) -> plant name, for every built-in plant."""
    return {f"cpsbench/{_native.plant_info(p)['id']}": p for p in _native.builtin_plants()}


def _register() -> None:
    for env_id, plant in ids().items():
        if env_id in gymnasium.registry:
            continue
        info = _native.plant_info(plant)
        # max_episode_steps is the plant's horizon: gymnasium.make's TimeLimit
        # truncates where the plant file says (and `max_episode_steps=N` moves it).
        gymnasium.register(
            id=env_id,
            entry_point="cpsbench.env:CpsbenchEnv",
            vector_entry_point="cpsbench.vector:CpsbenchVectorEnv",
            max_episode_steps=info["horizon"],
            reward_threshold=info["reward_threshold"],
            kwargs={"plant": plant},
        )


_register()
