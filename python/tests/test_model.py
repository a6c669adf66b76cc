"""cpsbench.model: the plant linearised, the same numbers as `cpsbench linearize --json`."""

import json
import subprocess

import numpy as np
import pytest

import cpsbench


def test_model_equals_the_cli_and_the_analytic_cartpole(tmp_path, cpsbench_bin):
    m = cpsbench.model("cartpole", "reference")
    assert m["A"].shape == (4, 4) and m["B"].shape == (4, 1) and m["C"].shape == (4, 4) and m["D"].shape == (4, 1)
    assert m["states"] == ["x", "x_dot", "theta", "theta_dot"] and m["inputs"] == ["cart_force"]
    # Gymnasium's CartPole: ∂θ̈/∂θ = g / (l (4/3 − m_p/M)) at the top, times τ.
    assert m["A"][3, 2] == pytest.approx(0.02 * 9.8 / (0.5 * (4 / 3 - 0.1 / 1.1)), abs=1e-8)
    assert m["controllability_rank"] == 4 and m["observability_rank"] == 4
    # Continuous time from the reference's ODE; the Euler step is A = I + τ A_c.
    np.testing.assert_allclose(m["A"], np.eye(4) + 0.02 * m["continuous"]["A"], atol=1e-10)
    assert cpsbench.model("cartpole")["continuous"] is None
    assert abs(m["open_loop_eigenvalues"][0]) > 1.05
    assert np.all(np.abs(m["lqr"]["closed_loop_eigenvalues"]) < 1)
    out = tmp_path / "lin.json"
    r = subprocess.run(
        [str(cpsbench_bin), "linearize", "--plant", "cartpole", "--backend", "reference", "--json", str(out)],
        capture_output=True, text=True, timeout=60,
    )
    assert r.returncode == 0, r.stderr
    cli = json.loads(out.read_text())
    np.testing.assert_allclose(m["A"], np.array(cli["A"]), rtol=1e-14, atol=0)
    np.testing.assert_allclose(m["lqr"]["K"], np.array(cli["lqr"]["K"]), rtol=1e-14, atol=0)


def test_model_operating_points_and_errors():
    down = cpsbench.model("pendulum", "reference", state=[np.pi, 0.0])
    assert np.all(np.abs(down["open_loop_eigenvalues"]) <= 1 + 1e-9)
    assert cpsbench.model("acrobot")["lqr"] is None
    assert cpsbench.model("acrobot", q=[1, 1, 1, 1], r=[1])["lqr"]["K"].shape == (1, 4)
    with pytest.raises(ValueError, match="has 4 states"):
        cpsbench.model("cartpole", state=[0, 0])
    with pytest.raises(ValueError, match="R must be invertible"):
        cpsbench.model("cartpole", r=[0])
    with pytest.raises(ValueError, match="backend"):
        cpsbench.model("cartpole", "bullet")
