"""The joints of the package: no import circle, a thin LightningModule."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "src" / "depth360"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The package modules ``path`` imports, at module level or deferred inside a function (a deferred
    import hides a circle, it does not remove it); ``if TYPE_CHECKING:`` blocks do not count."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            node.body = []
    found: set[str] = set()
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for sub in ast.walk(tree):
        if isinstance(sub, ast.Import):
            found |= {a.name for a in sub.names}
        elif isinstance(sub, ast.ImportFrom):
            base = sub.module or ""
            if sub.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - sub.level + 1] + [base])
            for a in sub.names:  # a submodule, or a name defined by the module ``base``
                found.add(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base)
    # (Importing a.b.c runs a/__init__ first; a package importing its own children is no circle, a
    # child importing its package by name is, and shows as such.)
    return {m for m in found if m in modules and m != name}


def import_graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in PKG.rglob("*.py")}
    return {name: imports_of(path, set(files)) for name, path in files.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m) :] + [m]
            if m not in state and (cycle := visit(m)):
                return cycle
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (cycle := visit(n)):
            return cycle
    return None


def test_the_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_circle_in_the_package():
    graph = import_graph()
    assert "depth360.module" in graph and "depth360.cameras.providers" in graph["depth360.module"]
    assert find_cycle(graph) is None


def test_module_is_thin():
    source = (PKG / "module.py").read_text()
    assert len(source.splitlines()) <= 450
    # No camera dispatch, no inline J_bimg, no dashboard.
    for banned in (
        'model == "learned"',
        'model == "known"',
        "blended_image_loss",
        "dashboard import",
        "getattr(self, f",
    ):
        assert banned not in source, banned
    assert "depth360.dashboard" not in import_graph()["depth360.module"]


def test_the_repository_stands_alone():
    """No file points outside the checkout (a clone has nothing beside it); the design notes are here."""
    root = PKG.parents[1]
    assert (root / "docs" / "design.md").is_file()
    outside = ("../" + "shared", "NOTES" + " §", "/work" + "/")
    suffixes = {".py", ".md", ".yaml", ".yml", ".toml", ".sh", ".ipynb", ".cfg", ".txt", ""}
    found = []
    for path in root.rglob("*"):
        parts = path.relative_to(root).parts
        if (
            not path.is_file()
            or parts[0].startswith(".")
            or "egg-info" in str(path)
            or path.suffix not in suffixes
        ):
            continue
        if parts[0] in ("outputs", "multirun", "wandb", "lightning_logs", "data_cache", "runs"):
            continue
        text = path.read_text(errors="replace")
        found += [f"{path.relative_to(root)}: {s}" for s in outside if s in text]
    assert found == []
