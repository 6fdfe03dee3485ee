"""The layout of cosim.hil: no import circle, protocols only inside their own packages, one error root."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import cosim
from cosim.errors import HILError
from cosim.hil.protocols import ActuatorProtocol, ProtocolError, known_protocols, protocol_entry

HIL = Path(cosim.__file__).resolve().parent / "hil"
PROTOCOLS = ("mit", "cia402", "sca")


def _modules(root: Path) -> dict[str, tuple[Path, str]]:
    """``module name -> (file, package of its relative imports)`` for every module under ``root``."""
    out = {}
    for p in root.rglob("*.py"):
        parts = ("cosim",) + p.relative_to(root.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            out[".".join(parts[:-1])] = (p, ".".join(parts[:-1]))
        else:
            out[".".join(parts)] = (p, ".".join(parts[:-1]))
    return out


def _imports(path: Path, package: str) -> set[str]:
    """Every module a file imports (at module level or inside functions), with the packages above it."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [target] + [f"{target}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for n in names:
            parts = n.split(".")
            found |= {".".join(parts[:i]) for i in range(1, len(parts) + 1)}
    return found


def _graph() -> dict[str, set[str]]:
    mods = _modules(HIL)
    graph = {}
    for name, (path, package) in mods.items():
        # a module's own packages run before it: not an edge of its own
        above = {".".join(name.split(".")[:i]) for i in range(1, len(name.split(".")))}
        graph[name] = {m for m in _imports(path, package) if m in mods and m != name and m not in above}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(u: str) -> list[str] | None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state and (c := visit(v)):
                return c
        stack.pop()
        state[u] = 2
        return None

    for m in sorted(graph):
        if m not in state and (c := visit(m)):
            return c
    return None


def test_no_import_circle_in_hil():
    graph = _graph()
    assert "cosim.hil.protocols.mit.node" in graph and graph["cosim.hil.protocols.mit.node"]
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_cycle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_only_a_protocol_package_imports_a_protocol():
    # the generic loop, the node's processes, the session: they find a protocol in the registry
    for name, edges in _graph().items():
        for proto in PROTOCOLS:
            pkg = f"cosim.hil.protocols.{proto}"
            if name == pkg or name.startswith(pkg + "."):
                continue
            assert not any(e == pkg or e.startswith(pkg + ".") for e in edges), f"{name} imports {pkg}"


@pytest.mark.parametrize("name", PROTOCOLS)
def test_every_builtin_protocol_registers_its_class_and_virtual_node(name):
    from cosim.hil.virtual_node import VirtualDriveNode

    assert name in known_protocols()
    entry = protocol_entry(name)
    assert issubclass(entry.protocol, ActuatorProtocol) and entry.protocol.name == name
    assert issubclass(entry.load_node(), VirtualDriveNode)
    # codec, protocol, node: one folder per protocol
    assert {p.name for p in (HIL / "protocols" / name).glob("*.py")} >= {"__init__.py", "codec.py", "protocol.py", "node.py"}


def test_every_protocol_error_has_one_root():
    from cosim.hil.protocols.cia402.codec import Cia402FrameError, SdoAbortError
    from cosim.hil.protocols.mit.codec import MitCodecError
    from cosim.hil.protocols.sca.codec import ScaCodecError
    from cosim.hil.protocols.sca.protocol import ScaSetupError

    assert issubclass(ProtocolError, HILError)
    for err in (MitCodecError, Cia402FrameError, SdoAbortError, ScaCodecError, ScaSetupError):
        assert issubclass(err, ProtocolError)


def test_a_protocol_without_a_virtual_node_is_named():
    from cosim.hil.protocols import register_protocol
    from cosim.hil.protocols.mit import MitProtocol

    register_protocol("test-no-node", MitProtocol)
    with pytest.raises(ProtocolError, match=r"actuator protocol 'test-no-node' has no virtual node .*protocols with one: cia402, mit, sca"):
        protocol_entry("test-no-node").load_node()


def test_session_refuses_a_protocol_without_a_virtual_node_before_starting_anything(tmp_path):
    from cosim.hil.protocols import register_protocol
    from cosim.hil.protocols.mit import MitProtocol
    from cosim.hil.session import HILSession

    register_protocol("test-no-node", MitProtocol)
    scn = Path(cosim.__file__).resolve().parents[1] / "scenarios" / "hil-llrr2-pd.toml"
    with pytest.raises(HILError, match=r"scenario .*: hil.protocol = 'test-no-node': actuator protocol 'test-no-node' has no virtual node"):
        HILSession(scn, tmp_path / "o", overrides={"hil.protocol": "test-no-node"})
    assert not (tmp_path / "o" / "results.csv").exists()
