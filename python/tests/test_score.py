"""`cpsbench.evaluate` and `cpsbench.score`: the protocol's episodes for any
policy, equal to a matrix cell's numbers, scored against the fixed references."""

from __future__ import annotations

import csv
import json
import subprocess

import numpy as np
import pytest

import cpsbench
from conftest import REPO

ONNX = REPO / "examples" / "python" / "cartpole_reinforce.onnx"


def test_the_best_controller_scores_one_against_the_references():
    ev = cpsbench.evaluate("lqr", "cartpole")
    random, name, classical, fixed = ev.reference
    assert fixed and name == "lqr"
    # The same 100 episodes the reference was computed from, bit for bit.
    assert ev.mean_return == classical and ev.score == pytest.approx(1.0)
    assert len(ev.returns) == 100
    lo, hi = ev.score_ci
    assert lo <= ev.score <= hi


def test_a_matrix_cell_and_evaluate_agree_bit_for_bit(tmp_path, cpsbench_bin):
    m = tmp_path / "m.toml"
    m.write_text(
        '[matrix]\nname = "om"\nplants = ["cartpole"]\nseeds = [0, 1]\neval_noise = [0.0, 0.3]\n'
        f'eval_episodes = 12\nalso_greedy = true\n\n[[agents]]\nname = "torch"\nonnx = "{ONNX}"\n'
    )
    out = tmp_path / "out"
    r = subprocess.run([str(cpsbench_bin), "matrix", str(m), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    checked = 0
    for cell in sorted((out / "cells").iterdir()):
        seed = json.loads((cell / "config.json").read_text())["train"]["seed"]
        rows = list(csv.DictReader((cell / "eval_episodes.csv").open()))
        for i, sigma in enumerate([0.0, 0.3]):
            for greedy in (False, True):
                want = [r for r in rows if float(r["sigma"]) == sigma and r["greedy"] == str(greedy).lower()]
                ev = cpsbench.evaluate(
                    str(ONNX), "cartpole", sigma=sigma, sigma_index=i, episodes=12,
                    seed=cpsbench.matrix_eval_seed(seed), deterministic=greedy,
                )
                assert [float(r["return"]) for r in want] == ev.returns.tolist(), (cell.name, sigma, greedy)
                assert [int(r["length"]) for r in want] == ev.lengths.tolist()
                assert [int(r["violations"]) for r in want] == ev.violations.tolist()
                checked += 1
    assert checked == 8
    # σ = 0.3 makes the episodes differ: the comparison is not of constants.
    assert len({float(r["return"]) for r in rows}) > 2


def test_callables_torch_modules_and_actions():
    # Logits from a hand-written balancing rule, and the same rule as actions.
    def logits(obs):
        push = obs[:, 2] + 0.5 * obs[:, 3]
        return np.stack([-push, push], axis=1)

    a = cpsbench.evaluate(logits, "cpsbench/CartPole-v1", episodes=20)
    b = cpsbench.evaluate(lambda o: (o[:, 2] + 0.5 * o[:, 3] > 0).astype(int), "cartpole", episodes=20, output="actions")
    assert a.returns.tolist() == b.returns.tolist()
    assert a.score > 0.5
    torch = pytest.importorskip("torch")
    net = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.Tanh(), torch.nn.Linear(8, 2))
    t = cpsbench.evaluate(net, "cartpole", episodes=10, deterministic=False)
    assert len(t.returns) == 10 and t.score is not None
    # Continuous plants take mean commands.
    c = cpsbench.evaluate(lambda o: np.zeros((len(o), 1)), "pendulum-continuous", episodes=5, level="hard")
    assert c.level == "hard" and len(c.returns) == 5


def test_bad_policies_are_named_and_the_callables_error_is_raised():
    with pytest.raises(ValueError, match="shape"):
        cpsbench.evaluate(lambda o: np.zeros((len(o), 3)), "cartpole", episodes=2)
    with pytest.raises(ValueError, match="finite"):
        cpsbench.evaluate(lambda o: np.full((len(o), 2), np.nan), "cartpole", episodes=2)

    class Boom(Exception):
        pass

    def boom(o):
        raise Boom("from the policy")

    with pytest.raises(Boom, match="from the policy"):
        cpsbench.evaluate(boom, "cartpole", episodes=2)
    with pytest.raises(ValueError, match="sweep"):
        cpsbench.evaluate("lqr", "cartpole", sigma=0.2)
    with pytest.raises(ValueError, match="policy"):
        cpsbench.evaluate("nonsense", "cartpole", episodes=2)
    with pytest.raises(ValueError, match="not a cpsbench id"):
        cpsbench.evaluate("lqr", "cpsbench/Nope-v0")


def test_score_across_plants_uses_the_iqm():
    s = cpsbench.score("lqr", plants=["cartpole", "double-cartpole"], episodes=100)
    assert set(s["per_plant"]) == {"cartpole", "double-cartpole"}
    assert s["iqm"] == pytest.approx(1.0)
    assert s["per_plant"]["cartpole"].reference[3], "cartpole's anchors are the committed ones"
