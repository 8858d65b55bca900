"""``--help`` of the bslip executables, printed from the spec without touching DDS.

:func:`handle_help` is called first thing by every node ``main()``: with ``-h`` / ``--help``
(before any ``--ros-args``) it prints the usage, the executable's own options and every
parameter of its nodes (name, type, default, range, unit, description), and returns 0.
"""

from __future__ import annotations

import shutil
import sys
import textwrap
from collections.abc import Sequence

from bslip_ros.parameters.nodes import EXECUTABLES, NODES
from bslip_ros.parameters.params import Param

COLUMNS = ("name", "type", "default", "range", "unit")


def rows(params: Sequence[Param]) -> list[tuple[str, ...]]:
    """(name, type, default, range, unit, description) per parameter."""
    return [(p.name, p.type_name, p.default_text(), p.range_text(), p.unit,
             p.description + (" (read-only)" if p.read_only else "")) for p in params]


def parameter_table(params: Sequence[Param], width: int = 100, indent: str = "  ") -> str:
    """A plain-text table of ``params``, the description wrapped under each row."""
    table = rows(params)
    widths = [max(len(h), *(len(r[i]) for r in table)) for i, h in enumerate(COLUMNS)]
    widths[2] = min(widths[2], 24)
    fmt = indent + "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*COLUMNS).rstrip()]
    for row in table:
        lines.append(fmt.format(*row[:5]).rstrip())
        lines += textwrap.wrap(row[5], width=max(40, width - len(indent) - 4),
                               initial_indent=indent + "    ", subsequent_indent=indent + "    ")
    return "\n".join(lines)


def help_text(executable: str, description: str, options: str = "") -> str:
    """The whole ``--help`` text of ``executable``."""
    width = min(110, shutil.get_terminal_size((100, 24)).columns)
    nodes = EXECUTABLES[executable]
    out = [f"usage: {executable} [-h]{' [options]' if options else ''} "
           "[--ros-args [--params-file FILE] [-p [node:]name:=value] ...]", "",
           *textwrap.wrap(description, width), ""]
    if options:
        out += ["options:", options.rstrip(), ""]
    out += textwrap.wrap("Parameters (a params file's '/**:' block or the node's own block, "
                         "or -p; unknown names are refused, exit status 2; see "
                         "docs/parameters.md):", width) + [""]
    for node in nodes:
        for title, params in NODES[node]:
            if len(nodes) > 1 and title == "walker" and node != nodes[0]:
                out += [f"node {node}: the walker parameters above, and", ""] \
                    if len(NODES[node]) > 1 else [f"node {node}: the walker parameters above",
                                                  ""]
                continue
            out += [f"node {node}, {title}:", parameter_table(params, width), ""]
    out += ["exit status: 0 ok, 2 bad command line / params file / parameter value, "
            "3 the walk failed (shutdown_on_done or --strides)"]
    return "\n".join(out) + "\n"


def wants_help(argv: Sequence[str]) -> bool:
    """``-h`` / ``--help`` among the arguments before ``--ros-args``."""
    own = list(argv[1:])
    if "--ros-args" in own:
        own = own[:own.index("--ros-args")]
    return "-h" in own or "--help" in own


def handle_help(executable: str, description: str, argv: Sequence[str] | None = None,
                options: str = "") -> bool:
    """Print the help and return True when ``argv`` asks for it (the caller returns 0)."""
    if not wants_help(sys.argv if argv is None else argv):
        return False
    sys.stdout.write(help_text(executable, description, options))
    sys.stdout.flush()
    return True
