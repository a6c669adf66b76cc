"""Every ```python block of README.md and the guide (docs/src/**/*.md) runs.

Each block is a script of its own, run in a fresh interpreter from the
repository root (so `examples/...` and `docs/src/...` paths resolve), with
CPSBENCH_BIN set; a failure names the file and line of the block. A block
whose info string is ``python,no-run`` is shown but not run (keep that for
examples that take hours).
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from conftest import REPO

TIMEOUT_S = 120


@dataclass
class Block:
    file: str  # path from the repository root
    line: int  # line of the block's first code line (1-based)
    info: str
    code: str

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"


def markdown_files() -> list[Path]:
    return [REPO / "README.md", *sorted((REPO / "docs" / "src").rglob("*.md"))]


def blocks(text: str, where: str) -> list[Block]:
    """The fenced code blocks of a Markdown text (`where` names it)."""
    out: list[Block] = []
    info: str | None = None
    start = 0
    lines: list[str] = []
    for i, line in enumerate(text.splitlines(), start=1):
        fence = line.lstrip()
        if info is None:
            if fence.startswith("```"):
                info, start, lines = fence[3:].strip(), i + 1, []
        elif fence.startswith("```"):
            out.append(Block(where, start, info, "\n".join(lines) + "\n"))
            info = None
        else:
            lines.append(line)
    assert info is None, f"{where}:{start}: a code block is never closed"
    return out


def is_python(b: Block) -> bool:
    words = [w for w in b.info.replace(" ", ",").split(",") if w]
    return bool(words) and words[0] == "python"


def python_blocks() -> list[Block]:
    found = []
    for f in markdown_files():
        rel = f.relative_to(REPO).as_posix()
        found += [b for b in blocks(f.read_text(encoding="utf-8"), rel) if is_python(b)]
    return found


BLOCKS = python_blocks()


def test_the_docs_have_python_examples():
    # A parser that finds nothing would make every test below vacuous.
    assert len(BLOCKS) >= 6, [b.where for b in BLOCKS]
    assert any(b.file == "README.md" for b in BLOCKS)


@pytest.mark.parametrize("block", BLOCKS, ids=[b.where for b in BLOCKS])
def test_python_block_runs(block: Block, cpsbench_bin: Path, tmp_path: Path):
    if "no-run" in block.info.replace(" ", ",").split(","):
        pytest.skip(f"{block.where}: marked no-run")
    script = tmp_path / "block.py"
    script.write_text(block.code, encoding="utf-8")
    env = dict(os.environ)
    env["CPSBENCH_BIN"] = str(cpsbench_bin)
    # torch's own thread pool fights the other tests for the machine's cores;
    # one thread keeps the SB3 examples to seconds.
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("MPLBACKEND", "Agg")
    try:
        r = subprocess.run(
            [sys.executable, str(script)],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{block.where}: the example ran longer than {TIMEOUT_S} s (shorten it, or mark it python,no-run)")
    if r.returncode != 0:
        tail = "\n".join(r.stderr.strip().splitlines()[-25:])
        pytest.fail(f"{block.where}: the example failed (exit {r.returncode}):\n{tail}", pytrace=False)


def test_a_failing_block_names_its_file_and_line(cpsbench_bin: Path, tmp_path: Path):
    page = "# t\n\n```python\nraise SystemExit(3)\n```\n\n```python,no-run\nx\n```\n\n```sh\nls\n```\n"
    found = [b for b in blocks(page, "page.md") if is_python(b)]
    assert [(b.line, b.info) for b in found] == [(4, "python"), (8, "python,no-run")]
    with pytest.raises(pytest.fail.Exception, match=r"page\.md:4: the example failed \(exit 3\)"):
        test_python_block_runs(found[0], cpsbench_bin, tmp_path)
    with pytest.raises(pytest.skip.Exception, match="no-run"):
        test_python_block_runs(found[1], cpsbench_bin, tmp_path)
