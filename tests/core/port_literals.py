"""Find port access by position in component shells: ``self.u[3]``, ``y[0]``, ``self.y[:] = ...``.

Shells read and write ports by name through the port maps (``u[U.q_hip]``,
``y[Y.tau] = ...``). This walks Python files with :mod:`ast` and lists every
subscript by an integer constant (``[3]``, ``[-1]``), by arithmetic on one
(``[j + 1]``) or by a slice (``[1:3]``, ``[:]``) of

* ``u`` or ``y``, or any ``<expr>.u`` / ``<expr>.y`` (``self.u``, ``comp.y``);
* a name assigned from one of those in the same function (``u = self.u``,
  ``u, y = self.u, self.y``).

Run it as a script to list them (``python tests/core/port_literals.py
[PATH ...]``, default ``fmus/``); tests/core/test_port_literals.py counts them.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

__all__ = ["literal_subscripts", "scan"]

ROOT = Path(__file__).resolve().parents[2]
_PORT_NAMES = ("u", "y")


def _is_port_list(node: ast.AST, aliases: set[str]) -> bool:
    if isinstance(node, ast.Name):
        return node.id in _PORT_NAMES or node.id in aliases
    return isinstance(node, ast.Attribute) and node.attr in _PORT_NAMES


def _is_literal_index(node: ast.AST) -> bool:
    if isinstance(node, ast.Slice):
        return True
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        node = node.operand
    if isinstance(node, ast.BinOp):  # an offset from a position: y[j + 1]
        return _is_literal_index(node.left) or _is_literal_index(node.right)
    return isinstance(node, ast.Constant) and type(node.value) is int


def _aliases(scope: ast.AST) -> set[str]:
    """Names assigned from a port list anywhere in ``scope``."""
    found: set[str] = set()
    changed = True
    while changed:  # an alias of an alias
        changed = False
        for node in ast.walk(scope):
            if not isinstance(node, ast.Assign):
                continue
            for target in node.targets:
                pairs: list[tuple[ast.AST, ast.AST]] = [(target, node.value)]
                if isinstance(target, ast.Tuple) and isinstance(node.value, ast.Tuple):
                    pairs = list(zip(target.elts, node.value.elts))
                for t, v in pairs:
                    if isinstance(t, ast.Name) and t.id not in found and _is_port_list(v, found):
                        found.add(t.id)
                        changed = True
    return found


def literal_subscripts(path: Path) -> list[tuple[int, str]]:
    """(line, source text) of every positional port subscript in the file ``path``."""
    source = Path(path).read_text()
    tree = ast.parse(source, str(path))
    scopes: list[ast.AST] = [tree]
    scopes += [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))]
    hits: dict[tuple[int, int], str] = {}
    module_aliases = {
        t.id
        for n in tree.body
        if isinstance(n, ast.Assign) and _is_port_list(n.value, set())
        for t in n.targets
        if isinstance(t, ast.Name)
    }
    for scope in scopes:
        aliases = module_aliases | (_aliases(scope) if scope is not tree else set())
        for node in ast.walk(scope):
            if isinstance(node, ast.Subscript) and _is_port_list(node.value, aliases) and _is_literal_index(node.slice):
                hits[(node.lineno, node.col_offset)] = ast.get_source_segment(source, node) or ""
    return [(line, text) for (line, _), text in sorted(hits.items())]


def scan(paths: list[Path]) -> dict[Path, list[tuple[int, str]]]:
    """Every ``.py`` file under ``paths`` with its positional port subscripts (files with none left out)."""
    result: dict[Path, list[tuple[int, str]]] = {}
    for base in paths:
        files = [base] if base.is_file() else sorted(base.rglob("*.py"))
        for f in files:
            hits = literal_subscripts(f)
            if hits:
                result[f] = hits
    return result


def main(argv: list[str]) -> int:
    paths = [Path(a) for a in argv] or [ROOT / "fmus"]
    found = scan(paths)
    total = 0
    for f, hits in found.items():
        total += len(hits)
        print(f"{f}: {len(hits)}")
        for line, text in hits:
            print(f"  {line}: {text}")
    print(f"{total} positional port subscripts in {len(found)} files")
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
