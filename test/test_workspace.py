"""The package in a real ROS 2 workspace: rosdep keys, colcon build and test, the installed tree.

What a ROS user does with a source package, run offline:

- ``rosdep``: every key of package.xml resolves (``rosdep resolve --os=ubuntu:noble``, Jazzy's
  platform) against the rosdistro snapshot (index + jazzy/distribution.yaml + rosdep/base.yaml,
  python.yaml). The snapshot is ``shared/rosdistro`` beside the clone (or above it), or
  ``$BSLIP_ROSDISTRO``; without one, the reduced copy vendored in ``test/data/rosdistro``
  (the same files cut down to this package's keys; ``python test/test_workspace.py --vendor``
  rewrites it from a full snapshot, and a test checks that it is current).
- ``colcon build`` (colcon-core, colcon-ros, colcon-python-setup-py from PyPI, pinned in
  requirements.txt) of a copy of the package in a temporary ``ws/src``; then, from another
  directory, the installed ``lib/bslip_ros/bringup`` walks 3 strides with the installed
  ``share/bslip_ros/config/walker.yaml``, found through ament_index
  (``get_package_share_directory`` with ``AMENT_PREFIX_PATH`` = the install), and the bag it
  records is read back.
- ``colcon test`` runs a few ROS-free core tests of the copied package.
- The launch files (``launch/*.launch.xml``, installed to ``share/bslip_ros/launch``): every
  package, executable, file and argument they name exists in the installed tree (``launch``
  itself has no PyPI wheels, so the XML is checked, not launched).
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from bslip_ros.model.jit_cache import STAMP as JIT_STAMP

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
VENDORED = REPO / "test" / "data" / "rosdistro"
#: the snapshot's files, relative to its root
SNAPSHOT_FILES = ("index-v4.yaml", "jazzy/distribution.yaml", "rosdep/base.yaml",
                  "rosdep/python.yaml")
#: what a colcon workspace needs of the package (a copy: no .venv, build or cache files)
PACKAGE_ITEMS = ("package.xml", "setup.py", "setup.cfg", "pyproject.toml", "resource",
                 "bslip_ros", "config", "launch", "test")
#: ROS-free core tests that ``colcon test`` runs (fast: one stride each)
COLCON_TEST_SELECTION = ("test/test_model.py", "-k",
                         "energy_conserved or xc_round_trip or legs_only_push")
ROSDEP_OS = "ubuntu:noble"
DEPEND_TAGS = ("depend", "build_depend", "buildtool_depend", "exec_depend", "test_depend",
               "build_export_depend", "doc_depend")


# ---------------------------------------------------------------------------------------------
# rosdistro snapshot


def package_keys(package_xml: Path = REPO / "package.xml") -> list[str]:
    """Every dependency key of a package.xml, sorted."""
    root = ET.parse(package_xml).getroot()
    return sorted({e.text.strip() for tag in DEPEND_TAGS for e in root.findall(tag)})


def full_snapshot() -> Path | None:
    """The full rosdistro snapshot: ``$BSLIP_ROSDISTRO``, or ``shared/rosdistro`` in a parent."""
    candidates = [Path(os.environ["BSLIP_ROSDISTRO"])] if os.environ.get("BSLIP_ROSDISTRO") else []
    candidates += [parent / "shared" / "rosdistro" for parent in REPO.parents]
    for c in candidates:
        if all((c / f).is_file() for f in SNAPSHOT_FILES):
            return c
    return None


def reduced_snapshot(snapshot: Path, keys: list[str]) -> dict[str, object]:
    """The snapshot's files cut down to ``keys`` (parsed YAML per relative path).

    rosdep/*.yaml keep the rules of the keys they define; distribution.yaml keeps its
    header and the repositories that release one of the keys (a repository without a
    ``packages`` list releases the package of its own name).
    """
    def load(rel: str) -> dict:
        return yaml.safe_load((snapshot / rel).read_text())

    out: dict[str, object] = {"index-v4.yaml": load("index-v4.yaml")}
    for rel in ("rosdep/base.yaml", "rosdep/python.yaml"):
        rules = load(rel)
        out[rel] = {k: rules[k] for k in keys if k in rules}
    dist = load("jazzy/distribution.yaml")
    repos = {}
    for name, repo in dist["repositories"].items():
        released = (repo.get("release") or {}).get("packages", [name])
        if repo.get("release") and set(released) & set(keys):
            repos[name] = repo
    out["jazzy/distribution.yaml"] = {**dist, "repositories": repos}
    return out


def write_vendored(snapshot: Path, keys: list[str], dest: Path = VENDORED) -> None:
    """Rewrite ``test/data/rosdistro`` from a full snapshot (``--vendor``)."""
    for rel, data in reduced_snapshot(snapshot, keys).items():
        path = dest / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"# Reduced copy of {rel} of the rosdistro snapshot (see README.md here)"
                        "\n" + yaml.safe_dump(data, sort_keys=True))


def rosdistro_for_tests() -> Path:
    return full_snapshot() or VENDORED


def rosdep_env(snapshot: Path, home: Path) -> dict[str, str]:
    """Environment for an offline rosdep on ``snapshot`` (its README's recipe)."""
    sources = home / "sources.list.d"
    sources.mkdir(parents=True, exist_ok=True)
    (sources / "10-snapshot.list").write_text(
        "".join(f"yaml file://{snapshot / 'rosdep' / f}\n" for f in ("base.yaml", "python.yaml")))
    return {**os.environ, "ROSDEP_SOURCE_PATH": str(sources), "ROS_HOME": str(home / "ros_home"),
            "ROSDISTRO_INDEX_URL": f"file://{snapshot / 'index-v4.yaml'}",
            "ROS_DISTRO": "jazzy", "ROS_PYTHON_VERSION": "3"}


def tool(name: str) -> Path:
    """A console script of this venv (rosdep, colcon); skipped locally, an error under CI."""
    path = VENV_BIN / name
    if not path.is_file():
        message = f"{name} is not installed in {VENV_BIN}: run `make venv` (requirements.txt)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return path


def run(cmd: list, timeout: float = 180, **kwargs) -> subprocess.CompletedProcess:
    result = subprocess.run([str(c) for c in cmd], capture_output=True, text=True,
                            timeout=timeout, stdin=subprocess.DEVNULL, **kwargs)
    assert result.returncode == 0, (f"{' '.join(map(str, cmd))} exited {result.returncode}\n"
                                    f"stdout:\n{result.stdout[-4000:]}\n"
                                    f"stderr:\n{result.stderr[-4000:]}")
    return result


def test_every_package_xml_key_resolves_with_rosdep(tmp_path):
    rosdep = tool("rosdep")
    snapshot = rosdistro_for_tests()
    env = rosdep_env(snapshot, tmp_path)
    run([rosdep, "update", "--rosdistro", "jazzy"], env=env)
    src = tmp_path / "src" / "bslip_ros"
    src.mkdir(parents=True)
    shutil.copy(REPO / "package.xml", src)
    keys = run([rosdep, "keys", "--from-paths", src], env=env).stdout.split()
    assert sorted(keys) == package_keys(), "rosdep reads other keys than package.xml holds"
    resolved = run([rosdep, "resolve", *keys, f"--os={ROSDEP_OS}"], env=env).stdout
    for key in keys:
        assert f"#ROSDEP[{key}]" in resolved, f"{key}: no rule in {snapshot} for {ROSDEP_OS}"


def test_vendored_rosdistro_is_the_snapshot_reduced_to_our_keys():
    snapshot = full_snapshot()
    if snapshot is None:
        pytest.skip("no full rosdistro snapshot (shared/rosdistro, $BSLIP_ROSDISTRO) here")
    expected = reduced_snapshot(snapshot, package_keys())
    for rel, data in expected.items():
        path = VENDORED / rel
        assert path.is_file() and yaml.safe_load(path.read_text()) == data, (
            f"{path.relative_to(REPO)} is stale: run `.venv/bin/python test/test_workspace.py "
            "--vendor`")


# ---------------------------------------------------------------------------------------------
# colcon workspace


def _ignore(_dir: str, names: list[str]) -> list[str]:
    return [n for n in names if n in ("__pycache__", ".pytest_cache") or n.endswith(".egg-info")]


def seed_numba_cache(ws: Path, source: Path = REPO / "bslip_ros",
                     skip: Path | None = None) -> int:
    """Copy the source tree's compiled kernels (Numba's cache files, ``__pycache__/*.nbi``
    and ``*.nbc`` next to the modules) to every copy of the package under ``ws`` (build,
    install; src too unless it is ``skip``); returns the number of files copied.

    Numba (0.68) keys an in-tree cache entry by the SHA-256 of the module's source text (not
    its path or mtime), the function's bytecode, its signature and the CPU, so a byte-identical
    copy of the module loads them instead of compiling the kernel again (~15-20 s per
    process); a module that differs, or an entry that does not fit, is compiled as before.
    The source tree's cache is warm once any test has walked (in the full suite: all before
    this module); cold, the installed copy compiles as before, just slower."""
    cached = [p for p in source.rglob("__pycache__/*")
              if p.suffix in (".nbi", ".nbc") or p.name == JIT_STAMP]
    copies = [p.parent.parent for p in ws.rglob("bslip_ros/model/kernel.py")
              if skip is None or not p.is_relative_to(skip)]
    n = 0
    for root in copies:
        for path in cached:
            rel = path.relative_to(source)
            # the digest of the kernel's sources (model/jit_cache.py) goes with the caches, or
            # the copy drops them as stale
            stem = "kernel" if path.name == JIT_STAMP else path.name.split(".")[0]
            module = root / rel.parent.parent / (stem + ".py")
            target = root / rel
            if module.is_file():
                target.parent.mkdir(exist_ok=True)
                shutil.copy2(path, target)
                n += 1
    return n


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    """A colcon workspace with a copy of the package in src/, built (``colcon build``), with
    the source tree's compiled kernels seeded into the built and installed copies
    (:func:`seed_numba_cache`; not src/, which ``colcon test`` imports: it adopts the
    installed tree's, :func:`bslip_ros.model.jit_cache.prepare_cache`)."""
    colcon = tool("colcon")
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / "bslip_ros"
    src.mkdir(parents=True)
    for item in PACKAGE_ITEMS:
        if (REPO / item).is_dir():
            shutil.copytree(REPO / item, src / item, ignore=_ignore)
        else:
            shutil.copy2(REPO / item, src / item)
    env = {**os.environ, "COLCON_HOME": str(ws / ".colcon")}
    run([colcon, "build", "--packages-select", "bslip_ros"], cwd=ws, env=env)
    seed_numba_cache(ws, skip=ws / "src")
    return ws


@pytest.fixture(scope="module")
def install(workspace) -> Path:
    """The package's install prefix (colcon's default isolated layout: install/bslip_ros)."""
    return workspace / "install" / "bslip_ros"


def installed_env(install: Path) -> dict[str, str]:
    """What ``source install/setup.bash`` sets for this package: PYTHONPATH, AMENT_PREFIX_PATH."""
    (site,) = install.glob("lib/python3*/site-packages")
    return {**os.environ, "PYTHONPATH": str(site), "AMENT_PREFIX_PATH": str(install)}


def test_colcon_build_installs_executables_configs_launch_files(install):
    for exe in ("simulator", "controller", "analyzer", "bringup", "bslip"):
        path = install / "lib" / "bslip_ros" / exe
        assert path.is_file() and path.stat().st_mode & stat.S_IXUSR, f"lib/bslip_ros/{exe}"
    assert (install / "share/ament_index/resource_index/packages/bslip_ros").is_file()
    share = install / "share" / "bslip_ros"
    for sub, pattern in (("config", "*.yaml"), ("launch", "*.launch.xml")):
        on_disk = sorted(p.name for p in (REPO / sub).glob(pattern))
        assert on_disk and sorted(p.name for p in (share / sub).glob(pattern)) == on_disk


def test_ament_index_finds_the_installed_share_and_code(install, tmp_path):
    code = ("import bslip_ros, ament_index_python as a; print(bslip_ros.__file__); "
            "print(a.get_package_share_directory('bslip_ros'))")
    out = run([sys.executable, "-c", code], cwd=tmp_path, env=installed_env(install))
    module, share = out.stdout.split()
    assert Path(module).is_relative_to(install), f"imported {module}, not the install"
    assert Path(share) == install / "share" / "bslip_ros"
    assert (Path(share) / "config" / "walker.yaml").is_file()


def test_installed_bringup_walks_3_strides_from_another_directory(install, tmp_path):
    from bslip_ros.bags.reader import read_walker_bag

    env = installed_env(install)
    share = run([sys.executable, "-c", "import ament_index_python as a; "
                 "print(a.get_package_share_directory('bslip_ros'))"], env=env).stdout.strip()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    run([install / "lib" / "bslip_ros" / "bringup", "--strides", "3", "--ros-args",
         "--params-file", Path(share) / "config" / "walker.yaml"], timeout=150,
        cwd=elsewhere, env=env)
    bags = [p.parent for p in elsewhere.glob("bags/*/metadata.yaml")]
    assert len(bags) == 1, f"expected one bag under {elsewhere}/bags, found {bags}"
    bag = read_walker_bag(bags[0])
    assert bag.stride is not None and len(bag.stride) == 4, "3 strides = 4 stride poses"


def test_colcon_test_runs_the_core_tests(workspace):
    colcon = tool("colcon")
    env = {**os.environ, "COLCON_HOME": str(workspace / ".colcon")}
    run([colcon, "test", "--packages-select", "bslip_ros", "--pytest-args",
         *COLCON_TEST_SELECTION], cwd=workspace, env=env, timeout=240)
    suite = ET.parse(workspace / "build" / "bslip_ros" / "pytest.xml").getroot()
    suite = suite if suite.tag == "testsuite" else suite.find("testsuite")
    counts = {k: int(suite.get(k)) for k in ("tests", "failures", "errors")}
    assert counts["tests"] >= 3 and counts["failures"] == counts["errors"] == 0, counts
    # colcon test (cwd src/: `python -m pytest` imports that copy) reused the installed tree's
    # compiled kernel (copied: same files, same mtimes); it compiled nothing itself
    (site,) = (workspace / "install" / "bslip_ros").glob("lib/python3*/site-packages")
    installed = site / "bslip_ros" / "model" / "__pycache__"
    src = workspace / "src" / "bslip_ros" / "bslip_ros" / "model" / "__pycache__"
    theirs = {p.name: p.stat().st_mtime for p in installed.glob("kernel.*.nb[ic]")}
    ours = {p.name: p.stat().st_mtime for p in src.glob("kernel.*.nb[ic]")}
    if theirs:  # the installed tree was seeded (the source tree's cache was warm)
        assert ours, "colcon test imported no src/ copy that used the kernel"
        assert {n: theirs.get(n) for n in ours} == ours, "colcon test compiled the kernel"


def test_colcon_build_installs_each_executable_once(install):
    names = sorted(p.name for p in (install / "lib" / "bslip_ros").iterdir())
    assert names == ["analyzer", "bringup", "bslip", "controller", "fleet", "heartbeat",
                     "simulator"], \
        names


# ---------------------------------------------------------------------------------------------
# launch files


def _substitute(text: str, args: dict[str, str], install_root: Path, where: str) -> str:
    """Resolve the two substitutions our launch files use: $(var X), $(find-pkg-share P)."""
    while "$(" in text:
        start = text.index("$(")
        end = text.index(")", start)
        kind, *rest = text[start + 2:end].split()
        if kind == "var":
            assert rest[0] in args, f"{where}: $(var {rest[0]}) is not a declared <arg>"
            value = args[rest[0]]
        elif kind == "find-pkg-share":
            value = str(install_root / rest[0] / "share" / rest[0])
            assert Path(value).is_dir(), f"{where}: package {rest[0]} is not installed"
        else:
            raise AssertionError(f"{where}: substitution $({kind} ...) is not checked here")
        text = text[:start] + value + text[end + 1:]
    return text


LAUNCH_FILES = ("walker.launch.xml", "external_controller.launch.xml", "two_walkers.launch.xml")


@pytest.mark.parametrize("name", LAUNCH_FILES)
def test_launch_file_names_only_what_is_installed(install, name):
    from bslip_ros.parameters.nodes import known_names

    path = install / "share" / "bslip_ros" / "launch" / name
    root = ET.parse(path).getroot()
    assert root.tag == "launch"
    install_root = install.parent
    args = {}
    for a in root.iter("arg"):
        if a.get("value") is None:  # declared here (an <include>'s <arg value=> is passed on)
            args[a.get("name")] = _substitute(a.get("default", ""), args, install_root, name)
    nodes = list(root.iter("node"))
    includes = list(root.iter("include"))
    assert nodes or includes, f"{name}: no <node> nor <include>"
    assert "params_file" in args or includes, f"{name}: no params_file argument"
    for inc in includes:
        included = Path(_substitute(inc.get("file"), args, install_root, name))
        assert included.is_file(), f"{name}: includes {included}, not installed"
        declared = {a.get("name") for a in ET.parse(included).getroot().iter("arg")}
        for a in inc.iter("arg"):
            assert a.get("name") in declared, f"{name}: {included.name} has no arg {a.get('name')}"
            _substitute(a.get("value"), args, install_root, name)
    for node in nodes:
        pkg, exe, node_name = node.get("pkg"), node.get("exec"), node.get("name")
        exe_path = install_root / pkg / "lib" / pkg / exe
        assert exe_path.is_file() and os.access(exe_path, os.X_OK), f"{name}: {pkg}/{exe}"
        if node.get("namespace") is not None:
            _substitute(node.get("namespace"), args, install_root, name)
        for param in node.iter("param"):
            if param.get("from") is None:  # one parameter: a parameter of that node
                assert param.get("name") in known_names(node_name), \
                    f"{name}: {node_name} has no parameter {param.get('name')}"
                continue
            params_file = Path(_substitute(param.get("from"), args, install_root, name))
            assert params_file.is_file(), f"{name}: {params_file} does not exist"
            blocks = yaml.safe_load(params_file.read_text())
            assert f"/**/{node_name}" in blocks or "/**" in blocks, (
                f"{name}: {params_file.name} has no block for node {node_name} nor /**")


def test_launch_files_start_the_documented_nodes(install):
    share = install / "share" / "bslip_ros"
    execs = {name: sorted(n.get("exec") for n in ET.parse(share / "launch" / name).iter("node"))
             for name in ("walker.launch.xml", "external_controller.launch.xml")}
    assert execs["walker.launch.xml"] == ["analyzer", "controller", "simulator"]
    assert execs["external_controller.launch.xml"] == ["analyzer", "simulator"]
    # the external setup's default file leaves the leg placement to an outside controller
    walker = yaml.safe_load((share / "config" / "walker.yaml").read_text())
    assert walker["/**/bslip_simulator"]["ros__parameters"]["leg_placement"] == "external"


if __name__ == "__main__":
    if sys.argv[1:] != ["--vendor"]:
        sys.exit("usage: python test/test_workspace.py --vendor   (rewrite test/data/rosdistro)")
    found = full_snapshot()
    if found is None:
        sys.exit("no rosdistro snapshot found (shared/rosdistro or $BSLIP_ROSDISTRO)")
    write_vendored(found, package_keys())
    print(f"wrote {VENDORED} from {found}")
