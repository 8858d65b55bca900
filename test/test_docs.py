"""The README and docs/ name only things that exist.

Each page is scanned for what a reader would type or look up, and each is checked against the
code itself (imports, the real argparse parsers, the installed executables' ``--help``, the
parameter spec), not against a list kept here:

- dotted ``bslip_ros.x.y`` names (modules, functions, classes, constants) import;
- ``from bslip_ros.x import a, b`` lines in Python code blocks import;
- call-like names in the core's API page (``find_periodic(...)``, ``Walker.from_xc(...)``,
  ``walker.run_phase(...)``) exist in ``bslip_ros.model``;
- repository paths in backticks (``bslip_ros/nodes/controller.py``, ``bench/...``,
  ``config/...``) exist;
- ``bslip <command> --option`` usages: the command and every option are in the ``bslip``
  parser; ``bslip-<exe> --option`` / ``ros2 run bslip_ros <exe> --option``: the executable
  exists (setup.py) and its ``--help`` lists the option; ``ros2 launch bslip_ros <file>``: the
  launch file exists;
- relative links (``[x](nodes.md)``) outside HTML comments point at existing files;
- ROS parameters: every ``-p [node:]name:=value`` names a parameter of that node (the spec,
  ``bslip_ros.parameters.nodes``), and a backticked snake_case word that is not a parameter but
  within a typo of one (``max_stides``) is reported with the parameter it resembles.
"""

from __future__ import annotations

import ast
import builtins
import difflib
import functools
import importlib
import importlib.util
import inspect
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
#: top-level entries whose paths a page may name (others, e.g. install/, out/, are not ours)
REPO_TOP = ("bslip_ros/", "test/", "bench/", "config/", "launch/", "docs/", ".ci/", "resource/")

DOTTED = re.compile(r"(?<![\w/.])bslip_ros(?:\.[A-Za-z_]\w*)+")
INLINE = re.compile(r"(?<!`)`([^`\n]+)`(?!`)")
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
OPTION = re.compile(r"(?<![\w-])--[a-z][\w-]*")
BSLIP_CMD = re.compile(r"(?:^\s*|/)bslip\s+([a-z][\w-]*)(.*)")  # a command, not prose
EXE_CMD = re.compile(r"(?:^|[\s/(])(bslip-[a-z]+)\b(.*)")
ROS2_RUN = re.compile(r"\bros2 run bslip_ros ([\w-]+)(.*)")
ROS2_LAUNCH = re.compile(r"\bros2 launch bslip_ros ([\w.-]+)")
P_ARG = re.compile(r"(?<!\S)-p\s+([\w:]+):=")
#: placeholders in ``-p [node:]name:=value`` as the docs spell the syntax
PLACEHOLDERS = {"name", "node"}
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
COMMENT = re.compile(r"<!--.*?-->", re.S)
SNAKE = re.compile(r"^[a-z][a-z0-9]*(?:_[a-z0-9]+)+$")


def _rel(page: Path) -> str:
    return str(page.relative_to(REPO))


def code_lines(text: str) -> list[str]:
    """Inline code spans and the lines of fenced blocks (backslash continuations joined,
    ``#`` comments dropped, as are spans that are comments, e.g. a file's metadata line)."""
    lines = [s for s in INLINE.findall(FENCE.sub("", text)) if not s.startswith("#")]
    for _lang, body in FENCE.findall(text):
        for line in body.replace("\\\n", " ").splitlines():
            lines.append(re.sub(r"\s#.*$", "", line))
    return lines


def python_blocks(text: str) -> list[str]:
    return [body for lang, body in FENCE.findall(text) if lang == "python"]


# ---------------------------------------------------------------------------------------------
# Python names


def resolve(dotted: str) -> object:
    """Import the longest module prefix of ``dotted`` and get the rest as attributes."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError as exc:
            if exc.name and not ".".join(parts[:i]).startswith(exc.name):
                raise  # the module exists but one of its own imports is missing
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


def missing_dotted(text: str) -> list[str]:
    bad = []
    for name in sorted(set(DOTTED.findall(text))):
        try:
            resolve(name)
        except (ImportError, AttributeError) as exc:
            bad.append(f"{name} ({type(exc).__name__}: {exc})")
    return bad


def missing_imports(text: str) -> list[str]:
    bad = []
    for block in python_blocks(text):
        try:
            tree = ast.parse(block)
        except SyntaxError as exc:
            bad.append(f"python block does not parse: {exc}")
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("bslip_ros"):
                module = importlib.import_module(node.module)
                bad += [f"from {node.module} import {a.name}" for a in node.names
                        if not hasattr(module, a.name)]
    return bad


@functools.cache
def model_attribute_names() -> set[str]:
    """Every public name of bslip_ros.model and every attribute of its public classes."""
    model = importlib.import_module("bslip_ros.model")
    names = {n for n in dir(model) if not n.startswith("_")}
    for n in list(names):
        obj = getattr(model, n)
        if inspect.isclass(obj):
            names |= {a for a in dir(obj) if not a.startswith("_")}
            names |= set(getattr(obj, "__dataclass_fields__", {}))
    return names


@functools.cache
def model_argument_names() -> set[str]:
    """Parameter names of the model's public callables (``policy(...)`` describes the callable
    a caller passes as ``policy=``)."""
    model = importlib.import_module("bslip_ros.model")
    names: set[str] = set()
    for n in dir(model):
        obj = getattr(model, n)
        if n.startswith("_") or not callable(obj):
            continue
        targets = [obj] + [m for _, m in inspect.getmembers(obj, inspect.isfunction)
                           ] if inspect.isclass(obj) else [obj]
        for target in targets:
            try:
                names |= set(inspect.signature(target).parameters)
            except (TypeError, ValueError):
                continue
    return names


#: call-like names in formulas that are Python's or math's, not the model's (``cos(psi0 - beta)``)
NOT_MODEL_NAMES = set(dir(builtins)) | set(dir(math)) | {"np", "numpy"}


def missing_core_calls(text: str) -> list[str]:
    """Call-like names ``a(``, ``A.b(``, ``obj.b(`` in code spans of the core API page."""
    model = importlib.import_module("bslip_ros.model")
    bad = []
    for span in code_lines(text):
        for call in re.findall(r"(?<![\w.])([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)\(", span):
            head, *rest = call.split(".")
            if head in NOT_MODEL_NAMES:
                continue
            if not rest and head in model_argument_names():
                continue  # a callable the caller passes in, e.g. policy(leg, ...)
            if head[0].isupper() or not rest:  # a model name: Walker.from_xc, find_periodic
                try:
                    resolve(f"bslip_ros.model.{call}")
                except AttributeError:
                    bad.append(call)
            elif rest[-1] not in model_attribute_names() and not hasattr(model, head):
                bad.append(call)  # obj.method: no public class of the model has it
    return sorted(set(bad))


def missing_paths(text: str) -> list[str]:
    bad = []
    for span in INLINE.findall(text):
        path = span.strip()
        looks_like_file = path.endswith("/") or re.search(r"\.\w+$", path)  # not a gym id
        if (path.startswith(REPO_TOP) and re.fullmatch(r"[\w./-]+", path) and looks_like_file
                and not (REPO / path).exists()):
            bad.append(path)
    return bad


def missing_links(page: Path, text: str) -> list[str]:
    links = LINK.findall(COMMENT.sub("", text))
    return [t for t in links if "://" not in t and not (page.parent / t).exists()]


# ---------------------------------------------------------------------------------------------
# command lines


@functools.cache
def bslip_options() -> dict[str, set[str]]:
    """``{sub-command: its option strings}`` from the real ``bslip`` parser."""
    import argparse

    from bslip_ros.cli.main import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return {name: set(p._option_string_actions) for name, p in sub.choices.items()}


@functools.cache
def console_scripts() -> frozenset[str]:
    import importlib.metadata

    dist = importlib.metadata.distribution("bslip_ros")
    return frozenset(ep.name for ep in dist.entry_points if ep.group == "console_scripts")


@functools.cache
def executable_help(name: str) -> str | None:
    """``name --help`` (None before the spec's ``--help``, which exits without starting DDS:
    the executables would start their nodes instead)."""
    if importlib.util.find_spec("bslip_ros.parameters") is None:
        return None
    result = subprocess.run([str(VENV_BIN / name), "--help"], capture_output=True, text=True,
                            timeout=60, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, f"{name} --help exited {result.returncode}: {result.stderr}"
    return result.stdout


def _own_options(rest: str) -> list[str]:
    """The options of a command line before ``--ros-args`` and before a pipe."""
    options = OPTION.findall(rest.split("--ros-args")[0].split("|")[0])
    return [o for o in options if o != "--help"]


def bad_command_lines(text: str) -> list[str]:
    bad = []
    for line in code_lines(text):
        for cmd, rest in BSLIP_CMD.findall(line):
            options = bslip_options()
            if cmd not in options:
                bad.append(f"bslip {cmd}: no such command (line: {line.strip()})")
                continue
            bad += [f"bslip {cmd} {o}: no such option" for o in _own_options(rest)
                    if o not in options[cmd]]
        runs = [(f"bslip-{short}" if f"bslip-{short}" in console_scripts() else short, rest)
                for short, rest in ROS2_RUN.findall(line)]
        for exe, rest in EXE_CMD.findall(line) + runs:
            if exe not in console_scripts():
                bad.append(f"{exe}: no such executable (line: {line.strip()})")
                continue
            text_help = executable_help(exe)
            bad += [f"{exe} {o}: not in its --help" for o in _own_options(rest)
                    if text_help is not None and o not in text_help]
        for launch_file in ROS2_LAUNCH.findall(line):
            if not (REPO / "launch" / launch_file).is_file():
                bad.append(f"ros2 launch bslip_ros {launch_file}: no launch/{launch_file}")
    return bad


# ---------------------------------------------------------------------------------------------
# ROS parameters


def parameter_spec() -> dict[str, set[str]]:
    """``{node: the parameter names it accepts}`` from the spec."""
    from bslip_ros.parameters.nodes import NODES, known_names

    return {node: known_names(node) for node in NODES}


def bad_parameters(text: str, spec: dict[str, set[str]]) -> list[str]:
    every = set().union(*spec.values())
    bad = []
    for line in code_lines(text):
        for arg in P_ARG.findall(line):
            node, _, name = arg.rpartition(":")
            if name in PLACEHOLDERS:
                continue
            known = spec.get(node) if node else every
            if known is None:
                bad.append(f"-p {arg}:=: no node {node}")
            elif name not in known:
                near = difflib.get_close_matches(name, known, n=1)
                bad.append(f"-p {arg}:=: no parameter {name}" +
                           (f" (did you mean {near[0]}?)" if near else ""))
    python_names = model_attribute_names()
    for span in INLINE.findall(text):
        word = span.strip().split(":")[0]
        if SNAKE.match(word) and word not in every and word not in python_names:
            near = difflib.get_close_matches(word, every, n=1, cutoff=0.88)
            if near:
                bad.append(f"`{span}`: not a parameter; did you mean {near[0]}?")
    return bad


# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_python_names_exist(page):
    text = page.read_text(encoding="utf-8")
    bad = missing_dotted(text) + missing_imports(text)
    if page.name == "core_api.md":
        bad += [f"{c}(...): not in bslip_ros.model" for c in missing_core_calls(text)]
    assert not bad, f"{_rel(page)} names what does not exist:\n" + "\n".join(bad)


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_repository_paths_and_links_exist(page):
    text = page.read_text(encoding="utf-8")
    bad = missing_paths(text) + [f"link {t}" for t in missing_links(page, text)]
    assert not bad, f"{_rel(page)} names missing paths: {bad}"


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_command_lines_use_existing_commands_and_options(page):
    bad = bad_command_lines(page.read_text(encoding="utf-8"))
    assert not bad, f"{_rel(page)}:\n" + "\n".join(bad)


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_ros_parameters_exist(page):
    bad = bad_parameters(page.read_text(encoding="utf-8"), parameter_spec())
    assert not bad, f"{_rel(page)}:\n" + "\n".join(bad)


def test_the_checks_catch_what_they_are_for():
    """The scanners find a made-up function, option, command, path and parameter."""
    text = ("Call `bslip_ros.model.no_such_function` or `bslip_ros.nowhere`; see\n"
            "`bslip_ros/model/nothing.py`.\n\n```bash\nbslip solve --no-such-option 1\n"
            "bslip frobnicate\n.venv/bin/bslip-nothing --ros-args\n"
            "ros2 launch bslip_ros nothing.launch.xml\n```\n")
    assert len(missing_dotted(text)) == 2
    assert missing_paths(text + " `bslip_ros/Walker-v0` `bslip_ros/nowhere/`") == [
        "bslip_ros/model/nothing.py", "bslip_ros/nowhere/"]
    assert missing_links(REPO / "README.md", "[a](docs/nope.md) <!-- [b](nope2.md) -->") == [
        "docs/nope.md"]
    bad = bad_command_lines(text)
    assert any("--no-such-option" in b for b in bad) and any("frobnicate" in b for b in bad)
    assert any("bslip-nothing" in b for b in bad) and any("nothing.launch" in b for b in bad)
    assert missing_core_calls("`find_periodic(params)`, `Walker.nope(x)`, `cos(a - b)`, "
                              "`str(x)`") == ["Walker.nope"]
    spec = {"bslip_simulator": {"max_strides", "publish_rate"}}
    bad = bad_parameters("```\n-p bslip_simulator:max_stides:=5\n```\nand `publish_rat`", spec)
    assert len(bad) == 2 and all("did you mean" in b for b in bad)


#: the model page's old name, outside the repository (built so that this file does not cite it)
OLD_MODEL_PAGE = re.compile(r"(?<![\w/])" + "MODEL" + r"\.md")
SKIP_DIRS = {".venv", ".git", "build", "install", "log", "__pycache__", "data"}


def test_code_cites_the_model_page_in_the_repository():
    """The conventions page is docs/model.md; the shared page it came from is not in a clone."""
    bad = []
    for path in sorted(REPO.rglob("*")):
        rel = path.relative_to(REPO)
        if (SKIP_DIRS & set(rel.parts) or not path.is_file()
                or path.suffix not in {".py", ".md", ".yaml", ".xml", ".txt", ".cfg", ".toml"}):
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if OLD_MODEL_PAGE.search(line):
                bad.append(f"{rel}:{number}")
    assert not bad, ("cite docs/model.md instead (sed -i 's#\\(^\\|[^/A-Za-z_]\\)" + "MODEL"
                     + "\\.md#\\1docs/model.md#g' <files>): " + ", ".join(bad))
