"""The ament_python package is complete and installed: package.xml, setup.py, entry points.

These tests read the repo's own files and the installed .venv; no ROS graph needed.
"""

from __future__ import annotations

import ast
import configparser
import importlib.metadata
import importlib.util
import os
import re
import runpy
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import setuptools

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent

ROS_EXEC_DEPENDS = {
    "rclpy",
    "std_msgs",
    "geometry_msgs",
    "nav_msgs",
    "std_srvs",
    "visualization_msgs",
    "rosgraph_msgs",
    "diagnostic_msgs",
    "rcl_interfaces",
}
PY_EXEC_DEPENDS = {"python3-numpy", "python3-scipy", "python3-yaml", "python3-matplotlib",
                   "python3-numba"}
#: rosdep keys as spelt in rosdistro (test_workspace.py resolves every key with rosdep)
BAG_EXEC_DEPENDS = {"python3-rosbags-pip"}
#: imported by the package (bslip_ros.envs): rosdep's pip key
ENV_EXEC_DEPENDS = {"python3-gymnasium-pip"}
#: only the tests read bags with mcap / mcap-ros2-support (the package never imports them)
TEST_ONLY_DEPENDS = {"mcap-ros2-support"}


@pytest.fixture(scope="module")
def setup_kwargs() -> dict:
    """The keyword arguments setup.py passes to ``setuptools.setup`` (run from the repo root)."""
    captured: dict = {}
    original = setuptools.setup
    setuptools.setup = lambda **kwargs: captured.update(kwargs)
    cwd = Path.cwd()
    try:
        os.chdir(REPO)
        runpy.run_path(str(REPO / "setup.py"), run_name="__main__")
    finally:
        os.chdir(cwd)
        setuptools.setup = original
    assert captured, "setup.py did not call setuptools.setup"
    return captured


def console_scripts(kwargs: dict) -> dict[str, str]:
    """``{script name: "module:function"}`` from setup.py's entry points."""
    scripts = {}
    for spec in kwargs["entry_points"]["console_scripts"]:
        name, target = (part.strip() for part in spec.split("="))
        scripts[name] = target
    return scripts


def test_package_xml_is_format3_ament_python_with_the_dependencies():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "bslip_ros"
    assert root.findtext("export/build_type") == "ament_python"
    exec_depends = {e.text for e in root.findall("exec_depend")}
    missing = (ROS_EXEC_DEPENDS | PY_EXEC_DEPENDS | BAG_EXEC_DEPENDS | ENV_EXEC_DEPENDS) \
        - exec_depends
    assert not missing, f"package.xml lacks exec_depend {sorted(missing)}"
    test_depends = {e.text for e in root.findall("test_depend")}
    assert {"python3-pytest"} | TEST_ONLY_DEPENDS <= test_depends
    assert not TEST_ONLY_DEPENDS & exec_depends, "a test-only dependency is an exec_depend"


def test_package_imports_only_declared_third_party_modules():
    """Every third-party top-level module imported by bslip_ros/ is declared in package.xml
    (by its rosdep key) or is an optional import (foxglove: no rosdep key, pip only)."""
    declared = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
                "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm",
                "numba": "python3-numba", "rosbags": "python3-rosbags-pip",
                "gymnasium": "python3-gymnasium-pip",
                # installed with those: rosbags' compression modules, matplotlib's toolkits
                "backports": "python3-rosbags-pip", "lz4": "python3-rosbags-pip",
                "zstandard": "python3-rosbags-pip", "mpl_toolkits": "python3-matplotlib"}
    optional = {"foxglove", "dask", "distributed", "psutil"}
    root = ET.parse(REPO / "package.xml").getroot()
    keys = {e.text for e in root.findall("exec_depend")}
    stdlib = set(sys.stdlib_module_names)
    found = set()
    for path in (REPO / "bslip_ros").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    ros = {e.replace("-", "_") for e in keys} | {"rclpy", "builtin_interfaces", "rosidl_runtime_py"}
    third_party = {n for n in found - stdlib - {"bslip_ros", "__future__"}
                   if not n.endswith("_msgs") and not n.endswith("_srvs") and n not in ros}
    for name in sorted(third_party - optional):
        assert name in declared and declared[name] in keys, \
            f"bslip_ros imports {name}, not declared in package.xml"
    for tag in ("version", "description", "maintainer", "license"):
        assert (root.findtext(tag) or "").strip(), f"package.xml: empty <{tag}>"


def test_setup_py_installs_what_ament_needs(setup_kwargs):
    data_files = {dest: list(files) for dest, files in setup_kwargs["data_files"]}
    assert data_files["share/ament_index/resource_index/packages"] == ["resource/bslip_ros"]
    assert (REPO / "resource" / "bslip_ros").is_file()
    assert "package.xml" in data_files["share/bslip_ros"]
    installed_configs = {f for dest, files in data_files.items() if "config" in dest for f in files}
    on_disk = {str(p.relative_to(REPO)) for p in (REPO / "config").glob("*.yaml")}
    assert installed_configs == on_disk
    assert setup_kwargs["name"] == "bslip_ros"
    assert "bslip_ros" in setup_kwargs["packages"]
    assert not any(p == "test" or p.startswith("test.") for p in setup_kwargs["packages"])


def test_setup_cfg_puts_executables_where_ros2_run_looks():
    cfg = configparser.ConfigParser()
    cfg.read(REPO / "setup.cfg")
    assert cfg["develop"]["script_dir"] == "$base/lib/bslip_ros"
    assert cfg["install"]["install_scripts"] == "$base/lib/bslip_ros"


def test_installed_entry_points_match_setup_py(setup_kwargs):
    """The .venv install is current: same console scripts as setup.py, all on the venv's PATH."""
    expected = console_scripts(setup_kwargs)
    dist = importlib.metadata.distribution("bslip_ros")
    installed = {ep.name: ep.value for ep in dist.entry_points if ep.group == "console_scripts"}
    assert installed == expected, "stale install: run `make` (pip install -e . --no-deps)"
    for name in expected:
        assert (VENV_BIN / name).is_file(), f"{name} not in {VENV_BIN}"
    for name in ("bslip", "bslip-simulator", "bslip-controller", "bslip-analyzer",
                 "bslip-bringup", "bslip-heartbeat"):
        assert name in expected, f"setup.py lacks console script {name}"
    assert not {"simulator", "controller", "analyzer", "bringup"} & set(expected), \
        "the ROS names belong to lib/bslip_ros (colcon), not the venv"


def test_import_bslip_ros_is_this_checkout():
    out = subprocess.run(
        [sys.executable, "-c", "import bslip_ros; print(bslip_ros.__file__)"],
        cwd="/",
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout.strip()
    assert Path(out).resolve() == REPO / "bslip_ros" / "__init__.py"


def test_bslip_help_exits_zero():
    result = subprocess.run(
        [str(VENV_BIN / "bslip"), "--help"],
        capture_output=True,
        text=True,
        timeout=60,
        stdin=subprocess.DEVNULL,
    )
    assert result.returncode == 0, result.stderr
    assert "usage: bslip" in result.stdout


def _targets() -> list[str]:
    text = (REPO / "setup.py").read_text()
    return sorted(set(re.findall(r'"(bslip_ros\.[\w.]+:\w+)"', text)))


@pytest.mark.parametrize("target", _targets())
def test_entry_point_target_is_callable(target):
    """Each entry point names an existing function; a module not written yet is an xfail."""
    module_name, func_name = target.split(":")
    if importlib.util.find_spec(module_name) is None:
        pytest.xfail(f"{module_name} does not exist yet (entry point {target})")
    module = importlib.import_module(module_name)
    assert callable(getattr(module, func_name, None)), f"{target}: no callable {func_name}"


def test_colcon_style_install_puts_executables_where_ros2_run_looks(setup_kwargs, tmp_path):
    """The setup.py steps colcon's ament_python build runs give the ``ros2 run`` layout."""
    build, prefix = tmp_path / "build", tmp_path / "install"
    build.mkdir()
    result = subprocess.run(
        [sys.executable, "setup.py", "-q",
         "egg_info", "--egg-base", str(build),
         "build", "--build-base", str(build),
         "install", "--prefix", str(prefix), "--record", str(tmp_path / "record.txt"),
         "--single-version-externally-managed"],
        cwd=REPO, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )
    assert result.returncode == 0, result.stderr
    ros_names = {"bslip", "simulator", "controller", "analyzer", "bringup", "heartbeat", "fleet"}
    installed = sorted(p.name for p in (prefix / "lib" / "bslip_ros").iterdir())
    assert installed == sorted(ros_names), f"lib/bslip_ros holds {installed}: each exe once"
    assert len(console_scripts(setup_kwargs)) == len(ros_names)
    assert (prefix / "share/ament_index/resource_index/packages/bslip_ros").is_file()
    assert (prefix / "share/bslip_ros/package.xml").is_file()
    for config in (REPO / "config").glob("*.yaml"):
        assert (prefix / "share/bslip_ros/config" / config.name).is_file()
