"""`record=` writes the Rerun recording `cpsbench rollout --record` writes."""

from __future__ import annotations

import subprocess

import pytest

import cpsbench


def test_record_writes_an_rrd_on_close(tmp_path, cpsbench_bin):
    path = tmp_path / "run.rrd"
    env = cpsbench.make("cartpole", record=path)
    for seed in (0, 1):
        env.reset(seed=seed)
        for _ in range(30):
            *_, term, trunc, _ = env.step(1)
            if term or trunc:
                break
    assert not path.exists(), "written on close"
    env.close()
    data = path.read_bytes()
    theirs = tmp_path / "cli.rrd"
    subprocess.run(
        [str(cpsbench_bin), "rollout", "--plant", "cartpole", "--policy", "zero", "--episodes", "2",
         "--record", str(theirs)],
        check=True,
        capture_output=True,
    )
    cli = theirs.read_bytes()
    assert data[:4] == cli[:4], "same Rerun file format"
    assert len(data) > 1000
    env.close()  # idempotent


def test_record_to_a_bad_path_fails_before_any_episode(tmp_path):
    with pytest.raises(ValueError, match="record"):
        cpsbench.make("cartpole", record=tmp_path)  # a directory
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(ValueError, match="record"):
        cpsbench.make("cartpole", record=blocker / "x.rrd")


def test_record_creates_missing_folders(tmp_path):
    path = tmp_path / "new" / "dir" / "x.rrd"
    env = cpsbench.make("cartpole", record=path)
    env.reset(seed=0)
    env.step(0)
    env.close()
    assert path.stat().st_size > 0
