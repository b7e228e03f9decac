"""Build the ROS interface packages kept in interfaces/ into this virtual environment.

tf2_msgs and control_msgs are not published as PyPI wheels, but they build from their
interface definitions with the ros-jazzy-* wheels: plain CMake per package, installed into
the venv prefix (the wheels put share/, lib/ and include/ there). Run by scripts/setup.sh
with the venv's Python; once per venv: it returns at once when the interfaces import and
were built from the current definitions, build requirements and ROS wheels (a fingerprint
in .venv/.gripper_sim-interfaces).

What the wheels leave to us, and this script does:
- the build tools missing from the wheels' metadata: requirements-interfaces.txt;
- the rosidl Python generator exports of the installed message wheels name the include
  directories of the wheels' build container (`/opt/python/cp311-cp311/...`); CMake's
  generate step rejects a missing include directory, so they are pointed at this
  interpreter's include directory and this venv's numpy before the build;
- cmake, a C/C++ compiler, make (or ninja) and Python.h must be on the machine: checked
  first, reported in one line with the Debian packages that provide them.

Any failure ends with one line naming the log and exit status 1; files a failed build had
installed are removed again, so the venv never holds half of an interface package.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from collections.abc import Iterable, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
INTERFACES = ROOT / "interfaces"
#: Built in this order (neither depends on the other; the order only fixes the log's).
PACKAGES = ("tf2_msgs", "control_msgs")
BUILD_REQUIREMENTS = ROOT / "requirements-interfaces.txt"
#: What must import, and whose type support must load, for the venv to count as built.
CHECK = """
import control_msgs.action
import control_msgs.msg
import tf2_msgs.action
import tf2_msgs.msg
import tf2_msgs.srv

for interface in (
    tf2_msgs.msg.TFMessage,
    tf2_msgs.msg.TF2Error,
    tf2_msgs.srv.FrameGraph,
    tf2_msgs.action.LookupTransform,
    control_msgs.msg.GripperCommand,
    control_msgs.action.GripperCommand,
    control_msgs.action.ParallelGripperCommand,
):
    interface.__class__.__import_type_support__()
    if interface._TYPE_SUPPORT is None:
        raise SystemExit(f"no type support for {interface.__name__}")
"""
#: Environment variables a sourced ROS install sets; none may leak into the build or check.
FOREIGN_ENV = ("PYTHONPATH", "AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_PREFIX_PATH")


class BuildError(Exception):
    """The interfaces could not be built; the message is the one line to print."""


def say(message: str, *, error: bool = False) -> None:
    print(f"setup.sh: {message}", file=sys.stderr if error else sys.stdout, flush=True)


def venv_prefix() -> Path:
    """The virtual environment this script runs in (its sys.prefix)."""
    if sys.prefix == sys.base_prefix:
        raise BuildError(f"{Path(__file__).name} must run with .venv/bin/python")
    return Path(sys.prefix)


def clean_env(prefix: Path) -> dict[str, str]:
    """os.environ without a sourced ROS install, with the venv as the only ament prefix."""
    env = {k: v for k, v in os.environ.items() if k not in FOREIGN_ENV}
    env["AMENT_PREFIX_PATH"] = str(prefix)
    env["CMAKE_PREFIX_PATH"] = str(prefix)
    return env


def fingerprint() -> str:
    """Everything the built interfaces depend on: definitions, build inputs, ROS wheels."""
    digest = hashlib.sha256()
    sources = [Path(__file__).resolve(), BUILD_REQUIREMENTS]
    sources += sorted(p for p in INTERFACES.rglob("*") if p.is_file())
    for path in sources:
        digest.update(str(path.relative_to(ROOT)).encode() + b"\0" + path.read_bytes() + b"\0")
    # The ros-* wheels that hold the files (ros-jazzy-* are only names that require them:
    # adding one for a package already present changes nothing built here), and numpy.
    wheels = sorted(
        f"{name}=={version}"
        for name, version in (
            ((dist.metadata["Name"] or "").lower(), dist.version)
            for dist in importlib.metadata.distributions()
        )
        if name.startswith(("ros-", "numpy")) and not name.startswith("ros-jazzy-")
    )
    digest.update("\n".join([sys.version, *wheels]).encode())
    return digest.hexdigest()


def interfaces_import(python: Path, env: dict[str, str], log: Path | None = None) -> bool:
    """True when the interfaces import and load their type support in a fresh interpreter.

    With a log, the check's output (a traceback when it fails) is appended to it.
    """
    result = subprocess.run(
        [str(python), "-c", CHECK], env=env, capture_output=True, text=True, check=False
    )
    if log is not None:
        with log.open("a") as out:
            out.write(f"\nimport check of the built interfaces: exit {result.returncode}\n")
            out.write(result.stdout + result.stderr)
    return result.returncode == 0


def interfaces_import_here() -> bool:
    """The same check in this process (cheaper: no second interpreter); before any build."""
    if any(os.environ.get(name) for name in FOREIGN_ENV):
        return False  # a sourced ROS install could answer for the venv: ask a clean child
    try:
        exec(compile(CHECK, "<interface check>", "exec"), {})
    except (ImportError, SystemExit, OSError, AttributeError):
        return False
    return True


def missing_tools() -> list[tuple[str, str]]:
    """(what is missing, Debian package that provides it) for every absent build tool."""
    missing: list[tuple[str, str]] = []
    if shutil.which("cmake") is None:
        missing.append(("cmake", "cmake"))
    if not any(shutil.which(cc) for cc in (os.environ.get("CC", ""), "cc", "gcc", "clang") if cc):
        missing.append(("a C compiler", "gcc"))
    cxx_names = (os.environ.get("CXX", ""), "c++", "g++", "clang++")
    if not any(shutil.which(cxx) for cxx in cxx_names if cxx):
        missing.append(("a C++ compiler", "g++"))
    if shutil.which("ninja") is None and shutil.which("make") is None:
        missing.append(("make", "make"))
    header = Path(sysconfig.get_paths()["include"]) / "Python.h"
    if not header.is_file():
        version = f"{sys.version_info.major}.{sys.version_info.minor}"
        missing.append((f"Python.h ({header})", f"python{version}-dev"))
    return missing


def fix_generator_exports(prefix: Path) -> list[Path]:
    """Point the rosidl Python exports of the installed wheels at this interpreter.

    Each share/*/cmake/export_*__rosidl_generator_pyExport.cmake gives its imported target
    the Python and numpy include directories of the machine the wheel was built on. An
    entry that does not exist here and is a Python include directory (`.../include/pythonX.Y`)
    or numpy's (`.../numpy/_core/include`, `.../numpy/core/include`) is replaced by this
    interpreter's and this venv's numpy's; existing entries stay. Idempotent: a file already
    right is not written. Returns the files changed.
    """
    import numpy  # the venv's: the generated C extensions compile against its headers

    python_include = sysconfig.get_paths()["include"]
    numpy_include = numpy.get_include()
    property_line = re.compile(r'(INTERFACE_INCLUDE_DIRECTORIES\s+")([^"]*)(")')

    def replacement(entry: str) -> str:
        if not entry or Path(entry).exists():
            return entry
        if re.search(r"/include/python\d+\.\d+$", entry):
            return python_include
        if re.search(r"/numpy/(_core|core)/include$", entry):
            return numpy_include
        return entry

    def rewrite(match: re.Match[str]) -> str:
        entries = [replacement(e) for e in match.group(2).split(";")]
        return match.group(1) + ";".join(dict.fromkeys(entries)) + match.group(3)

    changed: list[Path] = []
    for path in sorted(prefix.glob("share/*/cmake/export_*__rosidl_generator_pyExport.cmake")):
        text = path.read_text()
        fixed = property_line.sub(rewrite, text)
        if fixed != text:
            path.write_text(fixed)
            changed.append(path)
    return changed


def installed_files(manifest: Path) -> list[Path]:
    if not manifest.is_file():
        return []
    return [Path(line) for line in manifest.read_text().splitlines() if line.strip()]


def remove_installed(paths: Iterable[Path], prefix: Path) -> None:
    """Delete what a previous or failed install put into the venv (only inside it).

    The files, then every directory they leave empty (with the __pycache__ of a directory
    left without Python sources): an empty tf2_msgs/msg/ would still import as a namespace
    package, and an empty egg-info directory makes pip warn.
    """
    parents: set[Path] = set()
    for path in paths:
        if prefix not in path.parents:
            continue
        if path.is_file() or path.is_symlink():
            path.unlink()
        parents.add(path.parent)
    for directory in sorted(parents, key=lambda p: len(p.parts), reverse=True):
        for candidate in (directory, *directory.parents):
            if candidate == prefix or prefix not in candidate.parents:
                break
            cache = candidate / "__pycache__"
            if cache.is_dir() and not any(candidate.glob("*.py")):
                shutil.rmtree(cache)
            try:
                candidate.rmdir()
            except OSError:  # not empty (or gone): its parents are not empty either
                break


def run(argv: Sequence[str], log: Path, env: dict[str, str]) -> None:
    with log.open("a") as out:
        out.write(f"\n$ {' '.join(argv)}\n")
        out.flush()
        status = subprocess.run(argv, stdout=out, stderr=subprocess.STDOUT, env=env, check=False)
    if status.returncode != 0:
        raise BuildError(f"'{' '.join(argv[:3])} ...' exited with {status.returncode}")


def build_package(name: str, prefix: Path, work: Path, log: Path, env: dict[str, str]) -> None:
    """Configure, compile and install one interface package into the venv prefix."""
    source = INTERFACES / name
    build = work / name
    shutil.rmtree(build, ignore_errors=True)  # from scratch: no stale generated code
    generator = ["-G", "Ninja"] if shutil.which("ninja") else []
    run(
        [
            "cmake",
            "-S",
            str(source),
            "-B",
            str(build),
            *generator,
            f"-DCMAKE_INSTALL_PREFIX={prefix}",
            f"-DPython3_EXECUTABLE={prefix / 'bin' / 'python'}",
            "-DBUILD_TESTING=OFF",
        ],
        log,
        env,
    )
    run(["cmake", "--build", str(build), "-j", str(os.cpu_count() or 1)], log, env)
    run(["cmake", "--install", str(build)], log, env)


def build(prefix: Path, env: dict[str, str]) -> None:
    work = prefix / "build-interfaces"
    work.mkdir(exist_ok=True)
    log = work / "build.log"
    log.write_text("")
    manifests = [work / name / "install_manifest.txt" for name in PACKAGES]
    python = prefix / "bin" / "python"
    try:
        # Whatever an earlier build installed goes first: a definition removed from
        # interfaces/ must not stay importable, and a failure must leave nothing behind.
        remove_installed((f for m in manifests for f in installed_files(m)), prefix)
        say(f"building tf2_msgs and control_msgs into .venv, once (log: {log})")
        say(f"installing the interface build tools ({BUILD_REQUIREMENTS.name})")
        pip = [str(python), "-m", "pip", "--disable-pip-version-check", "install", "--quiet"]
        run([*pip, "-r", str(BUILD_REQUIREMENTS)], log, env)
        changed = fix_generator_exports(prefix)
        with log.open("a") as out:
            out.write(f"\nrosidl Python exports pointed at this interpreter: {len(changed)}\n")
        for name in PACKAGES:
            say(f"building {name} into .venv")
            build_package(name, prefix, work, log, env)
        if not interfaces_import(python, env, log):
            raise BuildError("the built interfaces do not import")
    except BuildError:
        remove_installed((f for m in manifests for f in installed_files(m)), prefix)
        raise
    except OSError as error:
        remove_installed((f for m in manifests for f in installed_files(m)), prefix)
        raise BuildError(str(error)) from error


def main() -> int:
    try:
        prefix = venv_prefix()
        env = clean_env(prefix)
        stamp = prefix / ".gripper_sim-interfaces"
        python = prefix / "bin" / "python"
        built = stamp.is_file() and stamp.read_text().strip() == fingerprint()
        if built and (interfaces_import_here() or interfaces_import(python, env)):
            return 0
        stamp.unlink(missing_ok=True)
        missing = missing_tools()
        if missing:
            what = ", ".join(item for item, _ in missing)
            debs = " ".join(dict.fromkeys(deb for _, deb in missing))
            need = f"building tf2_msgs and control_msgs needs {what}"
            say(f"{need}; on Debian: apt-get install {debs}", error=True)
            return 1
        build(prefix, env)
        # After the build: installing the build tools is part of what the stamp covers.
        stamp.write_text(fingerprint() + "\n")
        say("tf2_msgs and control_msgs built into .venv")
        return 0
    except BuildError as error:
        log = Path(sys.prefix) / "build-interfaces" / "build.log"
        say(f"building tf2_msgs and control_msgs failed: {error}; log: {log}", error=True)
        return 1


if __name__ == "__main__":
    sys.exit(main())
