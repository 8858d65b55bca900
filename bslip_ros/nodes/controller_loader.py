"""``--controller my_pkg.my_module:MyController``: load a user's controller class.

The option of ``bslip-controller`` (the class in its own process) and ``bslip-bringup``
(in one process with the simulator).

The option names a class by import path, ``module.path:ClassName`` (as uvicorn or
setuptools entry points spell it). The module is imported with the current working
directory first on ``sys.path``, so a controller next to you (``examples/heading_controller.py``
run from the repository) is found without installing it. The class is either

- a controller: a subclass of :class:`bslip_ros.nodes.controller.PlacementController`
  (its ``configure`` gets the walker parameters), or any class with a
  ``placement(leg, state) -> (direction, frame)`` method (run as that function);
  constructed with no arguments and run by the built-in node,
  ``ControllerNode(controller=MyController())`` (node name ``bslip_controller``: it reads
  that block of the parameter file); or
- an rclpy ``Node`` subclass (e.g. a subclass of ``ControllerNode``), constructed with no
  arguments.

Every failure (bad spec, module not importable, no such class, the constructor raising) is a
:class:`ControllerLoadError` whose message starts with the option and its value, so
``bslip-bringup`` prints one line and exits with status 2.
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
from collections.abc import Callable

from rclpy.node import Node

from bslip_ros.nodes.runner import StartupError

OPTION = "--controller"


class ControllerLoadError(StartupError):
    """The ``--controller`` class cannot be loaded or built (the message says why); a
    :class:`StartupError`, so the runner prints it in one line and exits with status 2."""


def _split(spec: str) -> tuple[str, str]:
    module, sep, name = spec.partition(":")
    if not sep or not module or not name or not all(
            part.isidentifier() for part in module.split(".") + name.split(".")):
        raise ControllerLoadError(
            f"{OPTION} {spec!r}: expected 'module.path:ClassName' (e.g. "
            "examples.heading_controller:HeadingController)")
    return module, name


def load_controller_class(spec: str) -> type:
    """Import ``module.path:ClassName`` and return the class (ControllerLoadError if not)."""
    module_name, class_name = _split(spec)
    cwd = os.getcwd()
    if cwd not in sys.path:
        sys.path.insert(0, cwd)
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # noqa: BLE001 - ImportError or an error inside the module
        raise ControllerLoadError(f"{OPTION} {spec!r}: cannot import module {module_name!r} "
                                  f"(from {cwd}): {type(exc).__name__}: {exc}") from exc
    obj = module
    for part in class_name.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise ControllerLoadError(f"{OPTION} {spec!r}: module {module_name!r} has no "
                                      f"attribute {class_name!r}")
    if not inspect.isclass(obj):
        raise ControllerLoadError(f"{OPTION} {spec!r}: {class_name!r} is a "
                                  f"{type(obj).__name__}, not a class")
    return obj


def controller_factory(spec: str) -> Callable[[], Node]:
    """A factory (no arguments -> Node) for the class ``spec`` names (see module docstring).

    The class is imported now (errors at once, before any node starts); it is constructed
    when the factory is called, and a constructor error becomes a ControllerLoadError."""
    cls = load_controller_class(spec)
    if not issubclass(cls, Node) and not callable(getattr(cls, "placement", None)):
        raise ControllerLoadError(
            f"{OPTION} {spec!r}: {cls.__name__} is neither a controller (a subclass of "
            "bslip_ros.nodes.controller.PlacementController, or a class with a "
            "placement(leg, state) method) nor an rclpy Node")

    def build() -> Node:
        try:
            if issubclass(cls, Node):
                return cls()
            from bslip_ros.nodes.controller import ControllerNode, PlacementController

            controller = cls()
            if not isinstance(controller, PlacementController):
                controller = controller.placement  # run as a function of (leg, state)
            return ControllerNode(controller=controller, source=spec)
        except Exception as exc:  # noqa: BLE001 - any constructor error: one clear line
            raise ControllerLoadError(f"{OPTION} {spec!r}: {cls.__name__}() failed: "
                                      f"{type(exc).__name__}: {exc}") from exc

    return build
