"""Every code block of the README and the docs runs, so that no snippet can rot.

A block runs as written unless the HTML comment on the line before its fence says
otherwise:

- ``<!-- doc-test: skip: REASON -->``: not run, for the stated reason (an install, a
  server, the test suite itself);
- ``<!-- doc-test: replace: OLD => NEW -->``: run with OLD replaced by NEW (a shorter
  budget); several replacements are separated by `` ; ``;
- ``<!-- doc-test: slow -->``: run only with ``pytest -m slow`` (minutes);
- ``<!-- doc-test: expect: TEXT -->``: run, and its output must hold TEXT, which the page
  must quote in backticks (so that the prose says what the block prints).

Python blocks run in a fresh interpreter each, bash blocks as one script (``set -e``) with
this interpreter first on PATH, both in a stand-in for the repository root (:func:`workdir`:
a temporary folder with a link to every top-level entry of the repository but ``runs/`` and
``out/``), so that the recipes' outputs (``runs/first``, ``out/...``) never touch the user's
own: a test run once replaced a freshly trained ``runs/first/model.zip``. Plus: the
generated reference tables are current, and the site builds with ``mkdocs build --strict``.
"""

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import USER_FOLDERS

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)\s*$")
DIRECTIVE = re.compile(r"^<!-- doc-test: (.*?) -->\s*$")


@dataclass
class Block:
    page: Path
    line: int
    lang: str
    code: str
    directive: str

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def _blocks(page: Path) -> list[Block]:
    out, lines = [], page.read_text().splitlines()
    k = 0
    while k < len(lines):
        match = FENCE.match(lines[k])
        if match and match.group(1):
            end = next(j for j in range(k + 1, len(lines)) if lines[j].startswith("```"))
            before = DIRECTIVE.match(lines[k - 1]) if k else None
            out.append(Block(page, k + 1, match.group(1), "\n".join(lines[k + 1:end]),
                             before.group(1) if before else ""))
            k = end
        k += 1
    return out


BLOCKS = [b for page in PAGES for b in _blocks(page) if b.lang in ("python", "bash")]


def _params():
    return [pytest.param(b, id=b.id, marks=[pytest.mark.slow] if b.directive == "slow" else [])
            for b in BLOCKS]


def _prepared(block: Block) -> str:
    code = block.code
    if block.directive.startswith("replace:"):
        for pair in block.directive[len("replace:"):].split(" ; "):
            old, new = (part.strip() for part in pair.split("=>"))
            assert old in code, f"{block.id}: replace target {old!r} not in the block"
            code = code.replace(old, new)
    return code




USER_PATH = re.compile(r"(?<![\w/.])(?:runs|out)/[\w./-]*")


def _user_files() -> dict[str, tuple[bool, int | None]]:
    """Whether each user folder exists, and each path under it that a doc block names
    with its modification time (None when absent)."""
    named = {m.group(0).rstrip("./") for b in BLOCKS for m in USER_PATH.finditer(b.code)}
    state = {name: ((ROOT / name).exists(), None) for name in USER_FOLDERS}
    for rel in named:
        path = ROOT / rel
        state[rel] = (path.exists(), path.stat().st_mtime_ns if path.exists() else None)
    return state


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """The folder the blocks run in (module docstring); on teardown, a check that no block
    created or changed ``runs/`` or ``out/`` or a path the docs name under them."""
    work = tmp_path_factory.mktemp("docs-root")
    for entry in ROOT.iterdir():
        if entry.name not in USER_FOLDERS and not entry.name.startswith("."):
            (work / entry.name).symlink_to(entry)
    before = _user_files()
    yield work
    changed = {k: v for k, v in _user_files().items() if before.get(k) != v}
    assert not changed, f"doc blocks wrote into the user's folders: {changed}"


def test_the_user_folder_guard_sees_the_recipes_outputs():
    """The guard watches what the recipes write (it would have caught runs/first)."""
    watched = _user_files()
    assert {"runs", "out", "runs/first/model.zip"} <= set(watched)


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1",
            "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg",
            "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}


@pytest.mark.parametrize("block", _params())
def test_code_block_runs(block: Block, workdir):
    if block.directive.startswith("skip:"):
        reason = block.directive[len("skip:"):].strip()
        assert reason, f"{block.id}: a skipped block must say why"
        pytest.skip(reason)
    code = _prepared(block)
    assert "pytest" not in code, f"{block.id}: a block that runs the tests must be skipped"
    if block.lang == "python":
        proc = subprocess.run([sys.executable, "-c", code], cwd=workdir, env=_env(),
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, f"{block.id}:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
        if block.directive.startswith("expect:"):
            expected = block.directive[len("expect:"):].strip()
            assert expected in proc.stdout, f"{block.id} printed {proc.stdout!r}"
            assert f"`{expected}" in block.page.read_text(), \
                f"{block.id}: the page does not quote {expected!r}"
        return
    proc = subprocess.run(["bash", "-c", "set -euo pipefail\n" + code], cwd=workdir, env=_env(),
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, f"{block.id}:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"


def test_every_page_is_in_the_site_nav():
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = {p.name for p in (ROOT / "docs").glob("*.md")}
    assert {p for p in pages if p not in nav} == set()


def test_generated_reference_tables_are_current():
    proc = subprocess.run([sys.executable, "tools/gen_docs.py", "--check"], cwd=ROOT,
                          env=_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.skipif(shutil.which("mkdocs") is None and
                    not (Path(sys.executable).parent / "mkdocs").exists(),
                    reason="mkdocs is in the docs extra")
def test_the_site_builds_strictly(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "--site-dir", str(tmp_path / "site")], cwd=ROOT,
                          env={**_env(), "NO_MKDOCS_2_WARNING": "1"},
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
