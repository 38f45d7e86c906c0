"""Code shape: no module under src/ over 400 lines, no function or method over 60 lines.

A newcomer reads a module in one sitting and a function on one screen. A function is counted from
its ``def`` line (decorators not included) to the last line of its body, docstring included; nested
functions count inside their parent and on their own. Table data (a big literal bound to a
module-level name) is not a function, so the function rule never meets it; a module made long by
such a table would need an entry in ``ALLOWED`` below, with its reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60

# Exemptions for table data only: {"path relative to src/" or "path::qualified.name": reason}.
# Keep it empty unless a literal table cannot reasonably live elsewhere.
ALLOWED: dict[str, str] = {}


def module_lines(source: str) -> int:
    """Physical lines in a module, as ``wc -l`` counts them."""
    return len(source.splitlines())


def long_functions(tree: ast.AST, limit: int = MAX_FUNCTION_LINES) -> list[tuple[str, int, int]]:
    """(qualified name, def line, length) of every function or method longer than ``limit`` lines."""
    found: list[tuple[str, int, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                name = f"{prefix}{child.name}"
                length = child.end_lineno - child.lineno + 1
                if length > limit:
                    found.append((name, child.lineno, length))
                visit(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(tree, "")
    return found


def shape_violations(root: Path = SRC) -> list[str]:
    """One line per module or function under ``root`` that breaks a size rule and is not in ``ALLOWED``."""
    problems: list[str] = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        source = path.read_text(encoding="utf-8")
        lines = module_lines(source)
        if lines > MAX_MODULE_LINES and rel not in ALLOWED:
            problems.append(f"{rel}: module has {lines} lines (limit {MAX_MODULE_LINES})")
        for name, lineno, length in long_functions(ast.parse(source, filename=str(path))):
            if f"{rel}::{name}" not in ALLOWED:
                problems.append(f"{rel}:{lineno}: {name} has {length} lines (limit {MAX_FUNCTION_LINES})")
    return problems


def test_no_module_or_function_is_too_long() -> None:
    problems = shape_violations()
    assert not problems, "code shape limits broken:\n" + "\n".join(problems)


def test_every_allowance_still_names_something_over_the_limit() -> None:
    """A stale exemption would silently cover the next long function of that name."""
    needed = set()
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).as_posix()
        source = path.read_text(encoding="utf-8")
        if module_lines(source) > MAX_MODULE_LINES:
            needed.add(rel)
        needed.update(f"{rel}::{name}" for name, _, _ in long_functions(ast.parse(source)))
    assert not set(ALLOWED) - needed, f"exemptions no longer needed: {sorted(set(ALLOWED) - needed)}"
    assert all(reason.strip() for reason in ALLOWED.values()), "every exemption needs a reason"


def test_the_check_catches_a_long_module_and_a_long_function(tmp_path: Path) -> None:
    """The rules bite: a 401-line module and a 61-line method are both reported, a 60-line one is not."""
    def body(indent: int) -> str:
        return "\n".join(f"{' ' * indent}x{i} = {i}" for i in range(59))  # def line + 59 = 60 lines

    ok = f"class A:\n    def fits(self):\n{body(8)}\n"
    long = f"def too_long():\n{body(4)}\n    y = 1\n    return y\n"  # 62 lines
    nested = f"def outer():\n    def inner():\n{body(8)}\n        z = 0\n    return inner\n"
    (tmp_path / "ok.py").write_text(ok)
    (tmp_path / "long.py").write_text(long)
    (tmp_path / "nested.py").write_text(nested)
    (tmp_path / "big.py").write_text("X = 1\n" * (MAX_MODULE_LINES + 1))
    problems = shape_violations(tmp_path)
    assert any(p.startswith("big.py: module has 401 lines") for p in problems)
    assert any("long.py:1: too_long has 62 lines" in p for p in problems)
    assert any("nested.py:2: outer.inner has 61 lines" in p for p in problems)
    assert any("nested.py:1: outer has 63 lines" in p for p in problems)
    assert not any(p.startswith("ok.py") for p in problems), problems


@pytest.mark.parametrize("source", ["async def f():\n" + "    pass\n" * 61])
def test_async_functions_count_too(source: str) -> None:
    assert long_functions(ast.parse(source)) == [("f", 1, 62)]
