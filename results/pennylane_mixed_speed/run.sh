#!/bin/bash
# PennyLane default.mixed, then the Rust density benches, back to back.
cd "$(dirname "$0")/../.."
# PL venv: python3.11 -m venv /work/venv-pl && /work/venv-pl/bin/pip install -r tests/fixtures/requirements.txt
PY=${PY:-/work/venv-pl/bin/python}
date -u
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 timeout 2400 "$PY" benches/pennylane_mixed.py > results/pennylane_mixed_speed/pennylane_output.txt 2>&1
echo "pl rc=$?"
date -u
cargo bench --bench policy_vqc -- density > results/pennylane_mixed_speed/rust_output.txt 2>&1
echo "rust rc=$?"
date -u
