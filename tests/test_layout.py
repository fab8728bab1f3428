"""The layout is the pipeline: no stage imports a later one, every module has its place, and
no room grows past the sizes docs/architecture.md promises."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: Stage order; a module may import its own stage, earlier ones and the base modules. Every
#: module of certify is either ranked here or a base module (test_every_module_has_a_place).
STAGES = {
    "certify.kernel": 1,
    "certify.bounds": 2,
    "certify.design": 3,
    "certify.certificate": 4,
    "certify.check": 5,
    "certify.abstraction": 6,
    "certify.pipeline": 7,
    "certify.check_tasks": 7,
    "certify.readiness": 7,
    "certify.receding": 8,
    "certify.online": 9,
    "certify.planning": 9,
    "certify.cli": 10,
    "certify.__main__": 11,
}
BASE = {
    "certify",
    "certify.errors",
    "certify.numbers",
    "certify.format",
    "certify.files",
    "certify.cluster",
    "certify.paper",
    "certify.theorem",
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
    for doc in ("docs/theory.md", "docs/architecture.md", "docs/checker.md"):
        assert (ROOT / doc).exists()


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def test_every_module_has_a_place() -> None:
    unplaced = [
        _module_of(p)
        for p in _modules("certify")
        if _module_of(p) not in BASE and _stage(_module_of(p)) is None
    ]
    assert not unplaced, f"rank these in STAGES or BASE (and docs/architecture.md): {unplaced}"


def test_the_model_and_the_reports_keep_their_side() -> None:
    """dynamics imports neither certify nor reports; of certify only the CLI imports reports."""
    for path in _modules("dynamics"):
        tree = ast.parse(path.read_text("utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.startswith(("certify", "reports")), (path, node.module)
    for path in _modules("certify"):
        text = path.read_text("utf-8")
        if "from reports" in text or "import reports" in text:
            assert _module_of(path).startswith("certify.cli"), path


def _functions(path: Path) -> list[tuple[str, int]]:
    tree = ast.parse(path.read_text("utf-8"))
    return [
        (f"{path.relative_to(ROOT)}:{node.name}", node.end_lineno - node.lineno + 1)
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.end_lineno
    ]


#: The sizes the code is held to (docs/architecture.md, "Sizes").
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 600
MAX_CHECKER_FILE_LINES = 350
#: The checker as a whole: its size when last measured (with the bounds by parts), so that
#: it does not grow unseen.
MAX_CHECKER_LINES = 3_750


def _lines(path: Path) -> int:
    return len(path.read_text("utf-8").splitlines())


def test_no_function_or_module_outgrows_its_room() -> None:
    paths = [p for package in ("dynamics", "certify", "reports") for p in _modules(package)]
    long_functions = [(f, n) for p in paths for f, n in _functions(p) if n > MAX_FUNCTION_LINES]
    assert not long_functions, long_functions
    big = [(str(p.relative_to(ROOT)), _lines(p)) for p in paths if _lines(p) > MAX_MODULE_LINES]
    assert not big, big


def test_the_checker_stays_readable() -> None:
    files = _modules("certify/check")
    big = [(p.name, _lines(p)) for p in files if _lines(p) > MAX_CHECKER_FILE_LINES]
    assert not big, big
    total = sum(_lines(p) for p in files)
    assert total <= MAX_CHECKER_LINES, total
