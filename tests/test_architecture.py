"""The import graph keeps DESIGN.md's promises: one way, no cycles, and the named separations.

Module-level imports only (a function may import a later layer lazily, e.g. the CLI's commands); read from the
source with ast, so the test sees what a reader sees.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "retarget"
# servo/ past its codecs and maps (which a robot model carries): the bus and the stream
STREAMING = ("retarget.servo.session", "retarget.servo.streamer", "retarget.servo.bus", "retarget.servo.transport",
             "retarget.servo.emulator")


def module_name(path: Path) -> str:
    """retarget.x.y of a source file (a package's __init__ is the package)."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def graph() -> dict[str, set[str]]:
    """Module -> the retarget modules it imports at module level (TYPE_CHECKING blocks left out)."""
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    edges: dict[str, set[str]] = {}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = set()
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                deps |= {f"{target}.{a.name}" if f"{target}.{a.name}" in files else target for a in node.names}
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("retarget"):
                deps.add(node.module)
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("retarget")}
        edges[name] = {d for d in deps if d in files and d != name}
    return edges


def reaches(edges: dict[str, set[str]], start: str) -> set[str]:
    """Every module `start` imports, directly or not."""
    seen, todo = set(), [start]
    while todo:
        for dep in edges[todo.pop()]:
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return seen


def test_no_import_cycles():
    edges = graph()
    cyclic = sorted(m for m in edges if m in reaches(edges, m))
    assert not cyclic, f"modules on an import cycle: {cyclic}"


@pytest.mark.parametrize("module, forbidden", [
    ("retarget.notation", ("retarget.robot", "retarget.decode", "retarget.plan", "retarget.servo")),
    ("retarget.decode", ("retarget.plan", *STREAMING, "retarget.pipeline", "retarget.cli")),
    ("retarget.plan", ("retarget.io", *STREAMING, "retarget.pipeline", "retarget.cli")),
    ("retarget.servo.streamer", ("retarget.notation", "retarget.decode", "retarget.plan", "retarget.tasks")),
    ("retarget.servo.session", ("retarget.notation", "retarget.decode", "retarget.plan", "retarget.tasks")),
    ("retarget.servo.config", ("retarget.robot",)),
    ("retarget.limits", ("retarget.robot", "retarget.servo")),
    ("retarget.io", ("retarget.decode", "retarget.plan", "retarget.robot", "retarget.servo")),
])
def test_a_layer_does_not_know_what_sits_above_it(module, forbidden):
    """Directly or through others: servo knows no Labanotation; notation knows no robot; io knows no decoder
    (it reads into poses.py's plain data); the decoder and the planner know no later stage."""
    edges = graph()
    starts = [m for m in edges if m == module or m.startswith(module + ".")]
    seen = set().union(*(reaches(edges, m) | {m} for m in starts))
    bad = sorted(m for m in seen for f in forbidden if m == f or m.startswith(f + "."))
    assert not bad, f"{module} imports {bad}"


@pytest.mark.parametrize("module", ["retarget.decode", "retarget.plan"])
def test_decode_and_plan_know_no_file_format(module):
    """Their own modules import neither io/ nor the file helpers (the robot model reads its TOML, below them)."""
    edges = graph()
    own = [m for m in edges if m == module or m.startswith(module + ".")]
    bad = sorted({d for m in own for d in edges[m] if d.startswith(("retarget.io", "retarget.files"))})
    assert not bad, f"{module} imports {bad}"


def test_nothing_imports_the_cli():
    edges = graph()
    assert not [m for m, deps in edges.items() if "retarget.cli" in deps and m != "retarget.__main__"]
