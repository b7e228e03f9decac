"""ament_python build script for gripper_sim.

colcon (`colcon build`) and pip (`pip install -e .`) both use this file. setup.cfg sends
the console scripts to lib/gripper_sim, where `ros2 run` looks; inside a virtual
environment setuptools ignores that setting and pip puts them on the venv's bin/.
"""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "gripper_sim"
HERE = Path(__file__).resolve().parent


def _config_files() -> list[str]:
    """Every file directly under config/ (paths relative to setup.py)."""
    files = (p for p in (HERE / "config").glob("*") if p.is_file())
    return sorted(p.relative_to(HERE).as_posix() for p in files)


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench", "bench.*"]),
    # Data the code reads: the paper's headline numbers and the reproduction's templates.
    package_data={
        PACKAGE: ["analysis/paper_numbers.json", "analysis/reproduce/templates/*.md"],
    },
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", _config_files()),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="gripper_sim developers",
    maintainer_email="dev@gripper-sim.example.org",
    description=(
        "Quasi-dynamic simulation of a planar two-finger underactuated hand, with ROS 2 nodes"
    ),
    license="Apache-2.0",
    python_requires=">=3.11",
    entry_points={
        "console_scripts": [
            "gripper-sim = gripper_sim.cli:main",
            "sim_node = gripper_sim.ros.sim_node:main",
            "grasp_controller = gripper_sim.ros.grasp_controller:main",
            "recorder = gripper_sim.ros.recorder:main",
        ],
    },
)
