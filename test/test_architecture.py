"""The package's layering: only `gripper_sim.ros` imports rclpy, and the layers below it
never import it.

The rule keeps the physics, the analysis, the pictures and the bag tools usable (and
testable) on a machine without ROS 2, and keeps the nodes thin adapters over them.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "gripper_sim"
#: Packages (under gripper_sim) that may import rclpy.
ROS_PACKAGES = ("ros",)
#: Packages that must not import gripper_sim.ros, not even lazily inside a function.
#: (The command line may: its ROS subcommands import gripper_sim.ros when they run.)
BELOW_ROS = ("core", "model", "protocol", "analysis", "viz", "bags", "live")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules(*, ros: bool) -> list[str]:
    """Every module of the package inside (ros=True) or outside the ROS packages."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).parts
        in_ros = len(rel) > 1 and rel[0] in ROS_PACKAGES
        if in_ros == ros:
            out.append(_module_name(path))
    return out


#: Imports every module given in argv[1:] in order and reports the first one after whose
#: import rclpy is loaded (null if none).
_PROBE = """
import importlib, json, sys
first = None
for name in sys.argv[1:]:
    importlib.import_module(name)
    if "rclpy" in sys.modules:
        first = name
        break
print(json.dumps({"first": first}))
"""


def _first_rclpy_importer(modules: list[str]) -> str | None:
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, *modules],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    first: str | None = result["first"]
    return first


def test_no_module_outside_ros_loads_rclpy() -> None:
    """Importing every non-ROS module (in a fresh interpreter) leaves rclpy unloaded."""
    modules = _modules(ros=False)
    assert len(modules) > 30, modules  # the walk found the package
    first = _first_rclpy_importer(modules)
    assert first is None, f"{first} imports rclpy (only gripper_sim.ros may)"


@pytest.mark.ros
def test_the_probe_sees_a_module_that_loads_rclpy() -> None:
    """The probe is not blind: a ROS module, imported after the others, is named."""
    assert _first_rclpy_importer([*_modules(ros=False)[:3], "gripper_sim.ros.msgs"]) == (
        "gripper_sim.ros.msgs"
    )


def _imported_modules(source: str, module: str, *, package: bool = False) -> set[str]:
    """Absolute names of the gripper_sim modules that the code of `module` imports (at any
    depth: function-level imports count too)."""
    here = module.split(".") if package else module.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)]
                name = ".".join([*base, *([node.module] if node.module else [])])
            else:
                name = node.module or ""
            out.add(name)
            out.update(f"{name}.{a.name}" for a in node.names)
    return {m for m in out if m.startswith("gripper_sim")}


def _ros_imports(path: Path) -> list[str]:
    names = _imported_modules(
        path.read_text(encoding="utf-8"), _module_name(path), package=path.name == "__init__.py"
    )
    return sorted(m for m in names if m == "gripper_sim.ros" or m.startswith("gripper_sim.ros."))


def test_lower_layers_never_import_the_ros_package() -> None:
    offenders = []
    for layer in BELOW_ROS:
        for path in sorted((PACKAGE / layer).rglob("*.py")):
            bad = _ros_imports(path)
            if bad:
                offenders.append(f"{path.relative_to(PACKAGE.parent)}: {', '.join(bad)}")
    assert not offenders, "\n".join(offenders)


@pytest.mark.parametrize(
    "source",
    [
        "from ..ros import client\n",
        "def f():\n    from ..ros.sweep import run_ros_sweep\n",
        "import gripper_sim.ros.recorder\n",
        "from gripper_sim.ros import msgs as rm\n",
    ],
)
def test_the_static_check_sees_every_form_of_ros_import(source: str) -> None:
    names = _imported_modules(source, "gripper_sim.viz.example")
    assert any(m.startswith("gripper_sim.ros") for m in names), names


def test_the_static_check_resolves_relative_imports() -> None:
    names = _imported_modules(
        "from ..model import engine\nfrom . import maps\n", "gripper_sim.viz.x"
    )
    assert {"gripper_sim.model.engine", "gripper_sim.viz.maps"} <= names
    assert not any(m.startswith("gripper_sim.ros") for m in names)
