"""Size limits of the code (issue 22), checked on the syntax tree: no node module over 350
lines, no function over 80 lines outside the compiled kernel (``bslip_ros/model/kernel.py``,
whose Numba functions stay whole for speed)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "bslip_ros"

#: the limits
NODE_MODULE_LINES = 350
FUNCTION_LINES = 80
#: exempt from the function limit: the compiled kernel
KERNEL = PACKAGE / "model" / "kernel.py"
#: functions over the limit when the limit came (2026-12-21), in modules other helpers were
#: editing then; each is to be split by its owner and then removed from here (the test fails
#: both for a new long function and for an entry here that is no longer long)
PENDING = frozenset({
    "analysis/continuation.py _walk",   # gaits
    "bags/analysis.py plot",            # bags
    "bags/integrity.py _scan",          # bags
    "bags/reader.py read_walker_bag",   # bags
    "cli/bag_commands.py _replay",      # bags
})


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


#: node modules over the limit on main of 2026-12-21 15:40 (each was <= 350 lines after the
#: split, 349 and 347, then grew with the loss, graph-guard, disturbance and info features
#: merged after it); to be split again and removed from here (same rule as PENDING)
PENDING_NODE_MODULES = frozenset({"nodes/recorder_node.py", "nodes/simulator.py"})


def test_no_node_module_is_over_the_limit():
    nodes = sorted((PACKAGE / "nodes").glob("*.py"))
    assert nodes, "no node modules found"
    long = {str(p.relative_to(PACKAGE)): n for p in nodes
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > NODE_MODULE_LINES}
    new = {name: n for name, n in long.items() if name not in PENDING_NODE_MODULES}
    assert not new, f"node modules over {NODE_MODULE_LINES} lines: {new}"
    done = sorted(PENDING_NODE_MODULES - set(long))
    assert not done, f"no longer over {NODE_MODULE_LINES} lines: remove from PENDING: {done}"


def test_no_function_is_over_the_limit():
    long = {}
    for path in _modules():
        if path == KERNEL:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                n = node.end_lineno - first + 1
                if n > FUNCTION_LINES:
                    long[f"{path.relative_to(PACKAGE)} {node.name}"] = n
    new = {name: n for name, n in long.items() if name not in PENDING}
    assert not new, f"functions over {FUNCTION_LINES} lines: {new}"
    done = sorted(PENDING - set(long))
    assert not done, f"no longer over {FUNCTION_LINES} lines: remove from PENDING: {done}"


def test_the_limits_catch_a_long_function(tmp_path):
    """The check itself: a function of 81 lines is found (the test above cannot pass by
    finding nothing)."""
    body = "\n".join(f"    x{i} = {i}" for i in range(80))
    tree = ast.parse(f"def f():\n{body}\n")
    (fn,) = tree.body
    assert fn.end_lineno - fn.lineno + 1 == FUNCTION_LINES + 1
