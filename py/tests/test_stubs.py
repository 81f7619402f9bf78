"""``robocook/_native.pyi`` says what the compiled module has: every public function, class and method of one is in
the other, so editors and type checkers see the module as it is."""
import ast
from pathlib import Path

from robocook import _native

STUB = Path(__file__).resolve().parents[1] / "robocook" / "_native.pyi"


def _public(names):
    return {n for n in names if not n.startswith("__")}


def test_the_stub_lists_the_module_as_it_is():
    tree = ast.parse(STUB.read_text())
    stub = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            stub[node.name] = None
        elif isinstance(node, ast.ClassDef):
            stub[node.name] = _public(n.name for n in node.body if isinstance(n, ast.FunctionDef))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            stub[node.target.id] = None
    module = _public(dir(_native)) - {"ERRORS"}
    assert _public(stub) == module, (
        f"in the module, not the stub: {sorted(module - set(stub))}; in the stub only: {sorted(set(stub) - module)}")
    for name, methods in stub.items():
        obj = getattr(_native, name)
        if methods is None or issubclass(obj, BaseException):
            continue
        have = _public(n for n in dir(obj) if callable(getattr(obj, n)))
        assert methods - {"__init__"} == have, f"{name}: stub {sorted(methods)}, module {sorted(have)}"
