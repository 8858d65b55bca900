"""setuptools build of the ament_python package ``bslip_ros``.

Used both by colcon (``colcon build --packages-select bslip_ros``; setup.cfg then puts the
executables into ``lib/bslip_ros`` so ``ros2 run bslip_ros <exe>`` finds them) and by
``pip install -e .`` into the repo's ``.venv`` (the Makefile; the console scripts land in
``.venv/bin``).
"""

import sys
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "bslip_ros"

#: (function, (venv name, ROS name)). The nodes' entries (bslip_ros.parameters.entry) answer
#: --help before importing rclpy. Each node has a ``bslip-*`` name for the venv's PATH and a
#: short name for ``ros2 run bslip_ros <name>`` and the launch files; each build installs ONE
#: of them (:func:`console_scripts`).
ENTRY_POINTS = {
    "bslip_ros.cli.main:main": ("bslip", "bslip"),
    "bslip_ros.parameters.entry:simulator": ("bslip-simulator", "simulator"),
    "bslip_ros.parameters.entry:controller": ("bslip-controller", "controller"),
    "bslip_ros.parameters.entry:analyzer": ("bslip-analyzer", "analyzer"),
    "bslip_ros.parameters.entry:bringup": ("bslip-bringup", "bringup"),
    "bslip_ros.parameters.entry:heartbeat": ("bslip-heartbeat", "heartbeat"),
    "bslip_ros.nodes.fleet:main": ("bslip-fleet", "fleet"),
}
#: setup.py commands of a colcon / ament_python build (``setup.py develop`` for
#: --symlink-install, ``install`` otherwise): their scripts go to lib/bslip_ros (setup.cfg)
ROS_COMMANDS = ("install", "develop")


def console_scripts(argv: list[str] = sys.argv) -> list[str]:
    """The short ROS names for a colcon build (lib/bslip_ros/simulator, ...), the ``bslip-*``
    names for pip (``pip install -e .``: .venv/bin/bslip-simulator, ...); never both, so
    every executable is installed once."""
    ros = any(cmd in argv[1:] for cmd in ROS_COMMANDS)
    return [f"{names[1] if ros else names[0]} = {target}"
            for target, names in ENTRY_POINTS.items()]


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.xml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="bslip_ros team",
    maintainer_email="team@bslip-ros.invalid",
    description="3D bipedal SLIP walker (Maus & Seyfarth, 'Walking in circles') for ROS 2",
    license="MIT",
    python_requires=">=3.10",
    tests_require=["pytest"],
    entry_points={"console_scripts": console_scripts()},
)
