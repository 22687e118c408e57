"""The house: one direction of dependency and no import circle, counting imports inside functions too.

harness -> controller, aircraft; controller -> the pure-data parts of aircraft; aircraft -> nothing of ours;
reports -> nothing of ours (it reads run folders) but harness's pure verdict rules (REPORTS_MAY_USE: how a
verdict counts, the paper's claims), so the terminal and the report count by one rule. The `vvroll` command
line (harness.cli) is the only place that reaches into reports, to build a report of the runs it flew.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("aircraft", "controller", "harness", "reports")
CONTROLLER_MAY_USE = {"aircraft.derivatives", "aircraft.reduced_model", "aircraft.condition", "aircraft.damage",
                      "aircraft.compiled", "aircraft.numba_cache"}
REPORTS_MAY_USE = {"harness.verdict_kinds", "harness.metrics"}  # data rules: no physics, no numba


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _imports(path: Path, name: str, known: set[str]) -> set[str]:
    """Project modules ``name`` imports anywhere in its file (module level or inside functions)."""
    found = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(p, m, set(mods)) for m, p in mods.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of modules (package __init__ edges to their own submodules left out), or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if n.startswith(m + "."):  # a package importing its own submodule is not a circle
                continue
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_no_import_circle():
    assert _cycle(_graph()) is None, " -> ".join(_cycle(_graph()))


def test_the_cycle_finder_finds_one():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_dependency_direction():
    bad = []
    for m, deps in _graph().items():
        top = m.split(".")[0]
        for d in deps:
            dtop = d.split(".")[0]
            if dtop == top:
                continue
            ok = {"aircraft": False, "reports": d in REPORTS_MAY_USE,
                  "controller": d in CONTROLLER_MAY_USE,
                  "harness": dtop in ("controller", "aircraft") or (dtop == "reports" and m.startswith("harness.cli"))}
            if not ok[top]:
                bad.append(f"{m} imports {d}")
    assert not bad, bad


def test_what_reports_may_use_of_harness_imports_no_physics():
    """harness.verdict_kinds imports nothing of ours; harness.metrics nothing but harness.targets."""
    graph = _graph()
    assert graph["harness.verdict_kinds"] == set()
    assert graph["harness.metrics"] <= {"harness.targets"} and graph["harness.targets"] == set()
