"""Scoring any policy by cpsbench's evaluation protocol (``cpsbench protocol``).

>>> import cpsbench
>>> ev = cpsbench.evaluate("lqr", "cartpole")                     # a controller, an .onnx or a policy file
>>> ev = cpsbench.evaluate(lambda obs: my_logits(obs), "cartpole")  # any callable: obs batch -> logits

The episodes are the very ones a matrix cell runs (the Rust evaluation, the
same seeds, lock-step batches): a policy is called on a batch of float32
observations ``[batch, obs_dim]`` and returns ``[batch, num_actions]`` logits on
a discrete plant (or ``[batch, dims]`` mean commands on a continuous one) — the
ONNX contract. ``deterministic=True`` takes the most probable action (the mean
command); ``False`` samples from the softmax with the protocol's seeded streams.
A callable that returns actions instead of logits: ``output="actions"``.
A torch module is called under ``torch.no_grad()``.

The score is ``(R − R_random) / (R_classical − R_random)`` with the protocol's
fixed reference scores of the plant and level; its 95% interval is a seeded
percentile bootstrap over the episodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from os import PathLike
from typing import Any, Callable, Sequence

import numpy as np

from . import _native
from ._ids import plant_of

#: Protocol version and its episodes per condition.
PROTOCOL_VERSION = _native.PROTOCOL_VERSION
EPISODES = _native.PROTOCOL_EPISODES
#: The protocol's σ sweep: σ's index picks the episode seeds, as in a matrix.
SIGMAS = (0.0, 0.05, 0.1)


@dataclass
class Evaluation:
    """One policy on one plant under one condition of the protocol."""

    plant: str
    level: str
    sigma: float
    deterministic: bool
    returns: np.ndarray
    lengths: np.ndarray
    violations: np.ndarray
    mean_return: float
    success_rate: float
    diverged: int
    #: ``(random, classical controller, its return, fixed)``: the anchors used.
    reference: tuple[float, str | None, float | None, bool]
    score: float | None = None
    score_ci: tuple[float, float] | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _callable(policy: Any, output: str, n_actions: int, continuous: bool) -> Any:
    """The policy as the native evaluation calls it (a callable from obs to logits), or as given."""
    if isinstance(policy, (str, PathLike)):
        return str(policy)
    fn = policy
    if hasattr(policy, "parameters") and hasattr(policy, "forward"):  # a torch module
        import torch

        module = policy

        def fn(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return module(torch.as_tensor(obs)).double().numpy()

    if not callable(fn):
        raise TypeError(f"policy: expected a callable, a torch module or a file path, got {policy!r}")
    if output == "logits" or continuous:
        return fn
    if output != "actions":
        raise ValueError(f'output: expected "logits" or "actions", got {output!r}')

    def from_actions(obs: np.ndarray) -> np.ndarray:
        a = np.asarray(fn(obs)).reshape(-1).astype(np.int64)
        logits = np.full((len(obs), n_actions), -1e9)
        if ((a < 0) | (a >= n_actions)).any():
            raise ValueError(f"policy: actions must be in 0..{n_actions - 1}, got {a}")
        logits[np.arange(len(obs)), a] = 0.0
        return logits

    return from_actions


def evaluate(
    policy: Any,
    plant: str | PathLike = "cartpole",
    *,
    sigma: float = 0.0,
    level: str | None = None,
    episodes: int = EPISODES,
    deterministic: bool = True,
    seed: int = 0,
    sigma_index: int | None = None,
    output: str = "logits",
    backend: str = "rapier",
) -> Evaluation:
    """Runs the protocol's ``episodes`` of ``policy`` on ``plant`` (a name, a
    ``cpsbench/…`` id or a plant file) at observation noise ``sigma`` and
    ``level`` (``None`` or ``"hard"``, …), and scores them.

    ``seed`` is the evaluation seed (the protocol's is 0; a matrix cell's is
    ``cpsbench.matrix_eval_seed(config_seed)``), ``sigma_index`` σ's position
    in the sweep (default: its index in :data:`SIGMAS`).
    """
    plant = plant_of(plant)
    info = _native.plant_info(plant)
    if sigma_index is None:
        if sigma not in SIGMAS:
            raise ValueError(f"sigma: {sigma} is not in the protocol's sweep {SIGMAS}; pass sigma_index")
        sigma_index = SIGMAS.index(sigma)
    continuous = info["action_box"] is not None
    fn = _callable(policy, output, len(info["action_names"]), continuous)
    r = _native.evaluate_protocol(
        fn, plant, backend, level, float(sigma), int(sigma_index), int(seed), int(episodes), bool(deterministic)
    )
    ref = _native.reference(plant, level or "none")
    ev = Evaluation(
        plant=info["name"],
        level=level or "none",
        sigma=float(sigma),
        deterministic=deterministic,
        returns=np.asarray(r["returns"]),
        lengths=np.asarray(r["lengths"]),
        violations=np.asarray(r["violations"]),
        mean_return=r["mean_return"],
        success_rate=r["success_rate"],
        diverged=r["diverged"],
        reference=ref,
    )
    random, _, classical, _ = ref
    if classical is not None and classical - random > 1e-9:
        scores = (ev.returns - random) / (classical - random)
        ev.score = float(scores.mean())
        rng = np.random.default_rng(2024)
        boots = rng.choice(scores, size=(2000, len(scores)), replace=True).mean(axis=1)
        ev.score_ci = (float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5)))
    return ev


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50% (rliable's aggregate)."""
    v = np.sort(np.asarray(values, dtype=np.float64))
    n = len(v)
    if n == 0:
        raise ValueError("iqm of no values")
    lo, hi = int(np.floor(0.25 * n)), int(np.ceil(0.75 * n))
    return float(v[lo:hi].mean()) if hi > lo else float(v.mean())


def score(policies: dict[str, Any] | Callable, plants: Sequence[str] | None = None, **options: Any) -> dict[str, Any]:
    """Scores a policy per plant (``{plant: policy}``, or one policy for every
    plant in ``plants``): each plant's :class:`Evaluation` and the IQM of their
    normalised scores across plants."""
    if not isinstance(policies, dict):
        if not plants:
            raise ValueError("plants: give the plants to score one policy on")
        policies = {p: policies for p in plants}
    evals = {p: evaluate(pol, p, **options) for p, pol in policies.items()}
    scored = [e.score for e in evals.values() if e.score is not None]
    return {"per_plant": evals, "iqm": iqm(scored) if scored else None}


def matrix_eval_seed(config_seed: int) -> int:
    """The evaluation seed of a matrix cell whose config.json has ``seed = config_seed``."""
    return _native.matrix_eval_seed(int(config_seed))
