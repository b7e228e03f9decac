"""`colcon build` of this package gives the standard ament_python layout of a Jazzy install.

The package source is copied into a temporary workspace (src/gripper_sim) and built with
colcon from the same environment as the tests. Checked: colcon identified the package as
`ros.ament_python` (an invalid package.xml silently makes it plain `python`), the ament
index marker, share/ files and config, the executables in lib/gripper_sim (where
`ros2 run` looks), and that each node started from the sourced install runs and exits
with status 0 on SIGINT.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import stat
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from ros_helpers.graph import TIMEOUT, Probe
from signals import default_sigint

pytestmark = pytest.mark.ros

SOURCE = Path(__file__).resolve().parents[2]
PACKAGE = "gripper_sim"
#: What a colcon build needs from the source tree (as a release tarball would ship it).
SOURCE_ENTRIES = ("package.xml", "setup.py", "setup.cfg", "resource", "gripper_sim", "config")
NODES = ("sim_node", "grasp_controller", "recorder")
EXECUTABLES = (*NODES, "gripper-sim")


@dataclass(frozen=True)
class Workspace:
    root: Path
    install: Path
    build_output: str

    @property
    def prefix(self) -> Path:
        return self.install / PACKAGE

    @property
    def lib_dir(self) -> Path:
        return self.prefix / "lib" / PACKAGE


def _colcon() -> str:
    """The colcon next to the running interpreter (the venv's), else the one on PATH."""
    beside = Path(sys.executable).parent / "colcon"
    if beside.is_file():
        return str(beside)
    found = shutil.which("colcon")
    if found is None:
        pytest.fail("colcon is not installed (it is in requirements-dev.txt)")
    return found


def _copy_source(dest: Path) -> None:
    dest.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "*.nbi", "*.nbc")
    for name in SOURCE_ENTRIES:
        src = SOURCE / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        else:
            shutil.copy2(src, dest / name)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Workspace:
    root = tmp_path_factory.mktemp("colcon_ws")
    _copy_source(root / "src" / PACKAGE)
    env = dict(os.environ)
    env["COLCON_HOME"] = str(root / "colcon_home")  # no user defaults / mixins
    env.pop("COLCON_DEFAULTS_FILE", None)
    proc = subprocess.run(
        [_colcon(), "build", "--packages-select", PACKAGE, "--event-handlers", "console_direct+"],
        cwd=root,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, f"colcon build failed:\n{proc.stdout}"
    return Workspace(root=root, install=root / "install", build_output=proc.stdout)


def test_identified_as_ament_python(workspace: Workspace) -> None:
    log = workspace.root / "log" / "latest_build" / "logger_all.log"
    text = log.read_text(encoding="utf-8")
    assert re.search(rf"type 'ros\.ament_python' and name '{PACKAGE}'", text), (
        "colcon did not identify the package as ros.ament_python (is package.xml valid for "
        "catkin_pkg?); identification lines:\n"
        + "\n".join(line for line in text.splitlines() if "with type" in line)
    )


def test_share_layout(workspace: Workspace) -> None:
    prefix = workspace.prefix
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    assert marker.is_file(), "ament index marker missing: ros2 run cannot find the package"
    assert (prefix / "share" / PACKAGE / "package.xml").is_file()
    installed = {p.name for p in (prefix / "share" / PACKAGE / "config").glob("*.yaml")}
    expected = {p.name for p in (SOURCE / "config").glob("*.yaml")}
    assert "reference.yaml" in expected
    assert expected <= installed


@pytest.mark.parametrize("name", EXECUTABLES)
def test_executable_in_lib_dir(workspace: Workspace, name: str) -> None:
    exe = workspace.lib_dir / name
    present = sorted(p.name for p in exe.parent.iterdir()) if exe.parent.is_dir() else []
    assert exe.is_file(), f"{exe} missing; lib/{PACKAGE} holds {present}"
    assert exe.stat().st_mode & stat.S_IXUSR, f"{exe} is not executable"


def _sourced(workspace: Workspace, command: str) -> list[str]:
    """A bash command line that sources the install (as a user would) and then runs command."""
    return ["bash", "-c", f'. "{workspace.install}/setup.sh" && {command}']


def test_ament_index_finds_the_install(workspace: Workspace) -> None:
    """What `ros2 run` relies on: the ament index resolves the package to this install."""
    code = (
        f"import {PACKAGE}; "
        "from ament_index_python.packages import get_package_prefix, "
        "get_package_share_directory as share; "
        f"print(get_package_prefix('{PACKAGE}')); print(share('{PACKAGE}')); "
        f"print({PACKAGE}.__file__)"
    )
    proc = subprocess.run(
        _sourced(workspace, f'exec "{sys.executable}" -c "{code}"'),
        cwd=workspace.root,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    prefix, share, module = proc.stdout.split()
    assert Path(prefix).resolve() == workspace.prefix.resolve()
    assert Path(share).resolve() == (workspace.prefix / "share" / PACKAGE).resolve()
    # The sourced install's copy of the package is imported, not the source tree's.
    assert Path(module).resolve().is_relative_to(workspace.prefix.resolve()), module


@pytest.mark.parametrize("name", NODES)
def test_node_exits_cleanly_on_sigint(workspace: Workspace, name: str, tmp_path: Path) -> None:
    """Ctrl-C of a running node (one the ROS graph shows): exit status 0. The signal is
    sent once the node is up, however long its imports take on a busy machine (a SIGINT
    during Python's imports is the interpreter's, not the node's)."""
    exe = workspace.lib_dir / name
    assert exe.is_file(), f"{exe} missing"
    out_path = tmp_path / f"{name}.out"
    status: int | None = None
    early: int | None = None
    probe = Probe(int(os.environ["ROS_DOMAIN_ID"]), "sigint_probe")
    with out_path.open("w", encoding="utf-8") as out:
        # `exec` so the node itself (not bash) receives the SIGINT.
        proc = subprocess.Popen(
            _sourced(workspace, f'exec "{exe}"'),
            cwd=tmp_path,
            stdout=out,
            stderr=subprocess.STDOUT,
            preexec_fn=default_sigint,
        )
        try:

            def up() -> bool:
                return proc.poll() is not None or bool(
                    set(probe.node.get_node_names()) - {"sigint_probe"}
                )

            probe.spin_until(up, TIMEOUT, f"{name} in the ROS graph")
            early = proc.poll()
            if early is None:
                proc.send_signal(signal.SIGINT)
                try:
                    status = proc.wait(timeout=TIMEOUT)  # a bound on failure only
                except subprocess.TimeoutExpired:
                    status = None
        finally:
            probe.close()
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    output = out_path.read_text(encoding="utf-8", errors="replace")
    assert early is None, f"{name} exited by itself with status {early}:\n{output}"
    assert status is not None, f"{name} still running {TIMEOUT} s after SIGINT"
    assert status == 0, f"{name} exited with status {status} on SIGINT (want 0):\n{output}"
