"""The packages' import graphs: no cycles (imports inside functions counted) and the layering
the README's Layout section describes."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    "acppo": ROOT / "packages" / "acppo" / "src" / "acppo",
    "mamujoco_pz": ROOT / "packages" / "mamujoco_pz" / "src" / "mamujoco_pz",
}


def module_name(package: str, path: Path, root: Path) -> str:
    parts = [package, *path.relative_to(root).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(package: str) -> dict[str, set[str]]:
    """Module -> the package's modules it imports, anywhere in its body (functions too)."""
    root = PACKAGES[package]
    modules = {module_name(package, p, root): p for p in root.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets: set[str] = set()
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:  # relative: resolve against this module's package
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[: len(base) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                names = [mod] + [f"{mod}.{a.name}" for a in node.names]
            else:
                continue
            for n in names:
                # the longest prefix that is one of the package's modules
                while n and n not in modules:
                    n = n.rpartition(".")[0]
                if n and n != name and n != package:
                    targets.add(n)
        graph[name] = targets
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every module that can reach itself, with one such path."""
    found = []
    for start in sorted(graph):
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in sorted(graph[node]):
                if nxt == start:
                    found.append([*path, start])
                    stack.clear()
                    break
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, [*path, nxt]))
    return found


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_no_import_cycle(package):
    assert cycles(import_graph(package)) == []


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}})[0] == ["a", "b", "c", "a"]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_acppo_layering():
    graph = import_graph("acppo")
    # The shared PPO base and the leaf policy layer know no algorithm variant.
    assert "acppo.acppo" not in graph["acppo.ppo"]
    leaf = {"acppo.policy", "acppo.networks", "acppo.algorithm", "acppo.config", "acppo.storage"}
    for name in leaf:
        assert graph[name] <= leaf, (name, graph[name] - leaf)
    # Algorithms do not reach the run machinery.
    machinery = {"acppo.trainer", "acppo.distributed", "acppo.evaluation", "acppo.rollout"}
    for algo in ("acppo.acppo", "acppo.ippo", "acppo.mappo", "acppo.happo", "acppo.hatrpo"):
        assert not graph[algo] & machinery, algo
    assert not graph["acppo.maddpg"] & machinery


def test_mamujoco_pz_does_not_import_torch():
    for path in PACKAGES["mamujoco_pz"].rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                assert not any(a.name.split(".")[0] == "torch" for a in node.names), path
            elif isinstance(node, ast.ImportFrom) and node.module:
                assert node.module.split(".")[0] != "torch", path
