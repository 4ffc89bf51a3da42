"""No function of the env library takes more than `MAX_POSITIONAL` positional parameters:
state travels in named groups (`massprops_env.core.engine.state.KernelGroups`, the estimator's
and the ML's), not in long positional lists kept in step by hand."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAX_POSITIONAL = 8


def _positional(node: ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda) -> list[str]:
    args = node.args
    names = [a.arg for a in (*args.posonlyargs, *args.args)]
    return names[1:] if names and names[0] in ("self", "cls") else names


def _functions(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            yield getattr(node, "name", "<lambda>"), node.lineno, _positional(node)


def test_the_scan_counts_positional_parameters(tmp_path):
    source = tmp_path / "m.py"
    source.write_text(
        "def f(a, b, /, c, *args, d=1, **kw): pass\nclass C:\n    def g(self, x, y): pass\n"
    )
    found = {name: params for name, _, params in _functions(source)}
    assert found == {"f": ["a", "b", "c"], "g": ["x", "y"]}


def test_no_env_function_takes_more_than_eight_positional_parameters():
    offenders = [
        f"{path.relative_to(ROOT)}:{line} {name} ({len(params)})"
        for path in sorted((ROOT / "massprops_env").rglob("*.py"))
        for name, line, params in _functions(path)
        if len(params) > MAX_POSITIONAL
    ]
    assert not offenders, "more than 8 positional parameters: " + ", ".join(offenders)
