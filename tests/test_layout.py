"""The layout is the pipeline: no stage imports a later one, the checker and reports stay small."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: Stage order; a module may import its own stage, earlier ones and the base modules.
STAGES = {
    "certify.kernel": 1,
    "certify.bounds": 2,
    "certify.design": 3,
    "certify.certificate": 4,
    "certify.check": 5,
    "certify.abstraction": 6,
    "certify.pipeline": 7,
    "certify.online": 7,
    "certify.check_tasks": 7,
    "certify.cli": 8,
}
BASE = {
    "certify",
    "certify.errors",
    "certify.numbers",
    "certify.format",
    "certify.files",
    "certify.cluster",
}
#: The one deliberate call against the stage order: the producer runs the checker's cover
#: verification before it states a bound (docs/architecture.md).
DELIBERATE = {
    ("certify.bounds.confirmation", "certify.check"),
    ("certify.bounds.provable", "certify.check"),
    ("certify.bounds.provable", "certify.check.cover_trees"),
}


def _stage(module: str) -> int | None:
    for prefix, rank in STAGES.items():
        if module == prefix or module.startswith(prefix + "."):
            return rank
    return None


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text("utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.append(node.module)
        elif isinstance(node, ast.Import):
            out.extend(a.name for a in node.names)
    return [m for m in out if m == "certify" or m.startswith("certify.")]


def _module_of(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def test_no_stage_imports_a_later_stage() -> None:
    wrong = []
    for path in sorted((ROOT / "certify").rglob("*.py")):
        module = _module_of(path)
        rank = _stage(module)
        for imported in _imports(path):
            if imported in BASE or module in BASE:
                continue
            other = _stage(imported)
            if (module, imported) in DELIBERATE:
                continue
            if rank is not None and other is not None and other > rank:
                wrong.append(f"{module} imports {imported}")
    assert not wrong, wrong


def test_the_checker_imports_nothing_else_of_certify() -> None:
    for path in sorted((ROOT / "certify" / "check").rglob("*.py")):
        for imported in _imports(path):
            assert imported.startswith("certify.check") or imported == "certify.errors", (
                path,
                imported,
            )


def test_reports_never_load_the_producer() -> None:
    code = (
        "import sys, reports; "
        "bad = [m for m in sys.modules if m in ('cvxpy', 'casadi', 'ival') or "
        "m.startswith(('certify.bounds', 'certify.design', 'certify.kernel', "
        "'certify.certificate.writer'))]; print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_no_module_cites_a_file_the_repository_lacks() -> None:
    for path in sorted(ROOT.glob("**/*.py")):
        if ".venv" in path.parts or ".ci-venv" in path.parts:
            continue
        assert "THEORY" + ".md" not in path.read_text("utf-8"), path
    for doc in ("docs/theory.md", "docs/architecture.md"):
        assert (ROOT / doc).exists()
