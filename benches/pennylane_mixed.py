#!/usr/bin/env python3
"""Time PennyLane ``default.mixed`` on the noisy circuit of the Rust bench
``bench_density`` (benches/policy_vqc.rs), for the speed comparison in
results/pennylane_mixed_speed/.

Run it with the pinned fixture environment (tests/fixtures/requirements.txt:
CPython 3.11, pennylane==0.45.1, numpy==2.4.6, autograd==1.8.0, scipy==1.17.1),
single-threaded like the Rust simulator::

    python3.11 -m venv /work/venv-pl
    /work/venv-pl/bin/pip install -r tests/fixtures/requirements.txt
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 /work/venv-pl/bin/python benches/pennylane_mixed.py

and, in the same session, ``cargo bench --bench policy_vqc -- density``.

The circuit (d qubits, L = 3 layers, data re-uploading, observables ⟨Z_i⟩ for
every wire) and noise model are those of ``bench_density``: after every gate,
on each wire it acts on, DepolarizingChannel (p1 = 0.001 after one-qubit
gates, p2 = 0.01 after each wire of a CNOT), AmplitudeDamping(0.002),
PhaseDamping(0.003); BitFlip(0.02) on every wire before measurement. The gate
order is the one of tests/fixtures/pennylane_mixed/make_fixtures.py.

Timed, per call (median of repeated calls after one warm-up):

* ``forward``: the d expectation values;
* ``grad_shift``: the gradient of H = Σ_k w_k ⟨Z_k⟩ with respect to every
  ``theta`` and every encoding angle by the parameter-shift rule
  (``diff_method="parameter-shift"``) — the same vector–Jacobian product as
  the Rust ``DensityCircuit::gradient`` (2 circuits per parameter either way);
* ``grad_backprop``: the same gradient by backpropagation through autograd
  (``diff_method="backprop"``), which has no Rust counterpart here.

A call slower than 5 s is timed once (its first call, warm-up included).
At d = 8 the parameter-shift gradient (2 circuits per parameter, 2·96 = 192
circuits of several seconds each) is not run: its line is the measured
forward time × 192, marked ``estimate``, a lower bound since it leaves out
the tape transforms.
"""

from __future__ import annotations

import math
import os
import statistics
import sys
import time

import numpy as onp
import pennylane as qml
from pennylane import numpy as pnp

L = 3
P1, P2, GAMMA, LAMBDA, READOUT = 0.001, 0.01, 0.002, 0.003, 0.02
# Calls per figure (the slow ones fewer); medians are reported.
REPEATS = {"forward": 20, "grad_backprop": 5, "grad_shift": 3}
BUDGET_S = 60.0  # stop repeating a figure after this much time
SLOW_S = 5.0


def make(d: int, diff_method: str):
    dev = qml.device("default.mixed", wires=d)

    def channels(p, w):
        qml.DepolarizingChannel(p, wires=w)
        qml.AmplitudeDamping(GAMMA, wires=w)
        qml.PhaseDamping(LAMBDA, wires=w)

    @qml.qnode(dev, diff_method=diff_method, interface="autograd")
    def circuit(theta, angles):
        for l in range(L):
            for i in range(d):
                qml.RX(angles[l][i], wires=i)
                channels(P1, i)
            for i in range(d):
                qml.RX(theta[l][i][0], wires=i)
                channels(P1, i)
                qml.RY(theta[l][i][1], wires=i)
                channels(P1, i)
                qml.RZ(theta[l][i][2], wires=i)
                channels(P1, i)
            for i in range(d - 1):
                qml.CNOT(wires=[i, i + 1])
                channels(P2, i)
                channels(P2, i + 1)
        for i in range(d):
            qml.BitFlip(READOUT, wires=i)
        return tuple(qml.expval(qml.Z(i)) for i in range(d))

    return circuit


def timed(f, name):
    # The first call is a warm-up (tape construction, caches), unless it is
    # slow enough (> SLOW_S) for that overhead not to matter: then it counts.
    t0 = time.perf_counter()
    f()
    first = time.perf_counter() - t0
    if first > SLOW_S:
        return first, 1
    times = []
    start = time.perf_counter()
    while len(times) < REPEATS[name] and (time.perf_counter() - start < BUDGET_S or not times):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), len(times)


def main():
    rng = onp.random.default_rng(8)
    print(f"pennylane {qml.__version__}, numpy {onp.__version__}, python {sys.version.split()[0]}, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    print(f"{'case':<22} {'median per call':>16} {'calls':>6}")
    for d in (4, 8):
        theta = pnp.array(rng.uniform(0, 2 * math.pi, size=(L, d, 3)), requires_grad=True)
        angles = pnp.array(rng.uniform(-1, 1, size=(L, d)), requires_grad=True)
        weights = onp.linspace(0.4, -0.4, d)
        fwd = make(d, "backprop")
        results = {}
        results["forward"] = timed(lambda: fwd(theta, angles), "forward")
        methods = [("backprop", "grad_backprop")]
        if d <= 4:
            methods.append(("parameter-shift", "grad_shift"))
        for method, name in methods:
            circuit = make(d, method)

            def h(t, a, circuit=circuit):
                return pnp.sum(pnp.stack(circuit(t, a)) * weights)

            grad = qml.grad(h, argnums=[0, 1])
            results[name] = timed(lambda grad=grad: grad(theta, angles), name)
        for name, (t, n) in results.items():
            print(f"{name + f' d{d}_L{L}':<22} {t * 1e3:>13.3f} ms {n:>6}")
        if d > 4:
            n_params = theta.size + angles.size
            t = results["forward"][0] * 2 * n_params
            print(f"{'grad_shift d' + str(d) + '_L' + str(L):<22} {t * 1e3:>13.3f} ms  estimate "
                  f"(forward x {2 * n_params} circuits)")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
