"""Shared helpers for the Python package's tests."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

import cpsbench

REPO = Path(__file__).resolve().parents[2]


def plants_and_backends():
    """Every built-in plant with every backend it has."""
    out = []
    for plant in cpsbench.builtin_plants():
        out.append((plant, "rapier"))
        if cpsbench.plant_info(plant)["has_reference"]:
            out.append((plant, "reference"))
    return out


@pytest.fixture(scope="session")
def cpsbench_bin() -> Path:
    """The `cpsbench` binary: $CPSBENCH_BIN, target/release/cpsbench, or on PATH.

    The README's test script builds it and sets $CPSBENCH_BIN, so there the
    tests that compare with the command line always run.
    """
    env = os.environ.get("CPSBENCH_BIN")
    if env:
        p = Path(env)
        assert p.is_file(), f"CPSBENCH_BIN={env} does not exist"
        return p
    for p in (REPO / "target" / "release" / "cpsbench", shutil.which("cpsbench")):
        if p and Path(p).is_file():
            return Path(p)
    pytest.skip("no cpsbench binary (build it with `cargo build --release` or set CPSBENCH_BIN)")
