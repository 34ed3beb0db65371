"""The house's shape: the layer contract holds and bites, and no import hides in a function.

The contract itself is `[tool.importlinter]` in pyproject.toml (import-linter); these tests
run it on every `make test`, so an upward import fails the build.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
ASSETS = Path(__file__).parent / "assets"

_LINT = "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"


def _lint(src: Path) -> subprocess.CompletedProcess:
    """import-linter with the project's contract on the package found under `src`."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    return subprocess.run(
        [sys.executable, "-c", _LINT, str(ROOT / "pyproject.toml"), "--no-cache"],
        cwd=src,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_layer_contract_holds():
    res = _lint(SRC)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "2 kept, 0 broken" in res.stdout


def test_layer_contract_rejects_an_upward_import(tmp_path):
    copy = tmp_path / "src"
    shutil.copytree(SRC / "lcil", copy / "lcil", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ASSETS / "upward_import.py", copy / "lcil" / "sim" / "upward_import.py")
    res = _lint(copy)
    assert res.returncode != 0, res.stdout
    assert "lcil.sim is not allowed to import lcil.report" in res.stdout
    assert "lcil.sim.upward_import -> lcil.report" in res.stdout


# --- imports inside functions -------------------------------------------------------------

LAZY_MARK = "lazily"


def _marked(lines: list[str], i: int) -> bool:
    """The import on line `i` says "lazily" on its own line, or a comment line does so right
    above the block of imports it starts (a trailing comment speaks for its line only)."""
    if LAZY_MARK in lines[i]:
        return True
    j = i - 1
    while j >= 0 and lines[j].strip().startswith(("#", "import ", "from ")):
        if lines[j].strip().startswith("#") and LAZY_MARK in lines[j]:
            return True
        j -= 1
    return False


def function_imports(source: str) -> list[tuple[int, str, bool]]:
    """(line, module, marked) of every import inside a function of `source`.

    `marked`: the import's line, or the comment and import lines right above it (one
    comment may speak for a block of imports), say why it is loaded lazily.
    """
    lines = source.splitlines()
    found: list[tuple[int, str, bool]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if in_function and isinstance(child, (ast.Import, ast.ImportFrom)):
                module = child.module if isinstance(child, ast.ImportFrom) else child.names[0].name
                if isinstance(child, ast.ImportFrom) and child.level:
                    module = "." * child.level + (module or "")
                found.append((child.lineno, module or "", _marked(lines, child.lineno - 1)))
            visit(child, inside)

    visit(ast.parse(source), False)
    return found


def test_function_import_scanner_sees_marked_and_unmarked_imports():
    src = (
        "import os\n"
        "def f():\n"
        "    import torch  # lazily: heavy\n"
        "    from lcil.sim import road\n"
        "    def g():\n"
        "        # lazily: an optional extra\n"
        "        import pygame\n"
        "        import pygame.display\n"
        "class C:\n"
        "    def m(self):\n"
        "        from . import x\n"
    )
    assert function_imports(src) == [
        (3, "torch", True),
        (4, "lcil.sim", False),
        (7, "pygame", True),
        (8, "pygame.display", True),
        (11, ".", False),
    ]


def test_every_import_inside_a_function_says_why_it_is_lazy():
    unmarked = []
    for path in sorted((SRC / "lcil").rglob("*.py")):
        for line, module, marked in function_imports(path.read_text()):
            if not marked:
                unmarked.append(f"{path.relative_to(SRC)}:{line} imports {module}")
    assert not unmarked, (
        "imports inside functions without a 'lazily' comment saying why "
        "(move them to the top of the module):\n" + "\n".join(unmarked)
    )


def test_import_lcil_stays_light():
    """`import lcil` registers the environment without loading torch or matplotlib."""
    code = "import sys, lcil; print(sorted(m for m in ('torch', 'matplotlib', 'gensim') if m in sys.modules))"
    res = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"
