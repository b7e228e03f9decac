#!/usr/bin/env bash
# Set up the project's virtual environment: .venv with Python 3.11, the packages in
# requirements-dev.txt, gripper_sim itself (editable, so the console scripts gripper-sim,
# sim_node, grasp_controller and recorder land on .venv/bin), and the ROS interface
# packages of interfaces/ (tf2_msgs, control_msgs), built with CMake by
# scripts/build_interfaces.py (needs cmake, a C/C++ compiler and Python.h).
#
# Idempotent: a second run with unchanged requirements, setup files and interface
# definitions does nothing.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="$root/.venv"
stamp="$venv/.gripper_sim-setup"

is_py311() { "$1" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; }

if [ ! -x "$venv/bin/python" ]; then
    python=""
    for candidate in python3.11 python3; do
        if command -v "$candidate" >/dev/null 2>&1 && is_py311 "$candidate"; then
            python="$candidate"
            break
        fi
    done
    if [ -z "$python" ]; then
        echo "setup.sh: Python 3.11 is required (python3.11 or python3 = 3.11); on Debian:" \
            "apt-get install python3.11 python3.11-venv" >&2
        exit 1
    fi
    echo "setup.sh: creating .venv with $(command -v "$python")"
    "$python" -m venv "$venv"
fi
if ! is_py311 "$venv/bin/python"; then
    echo "setup.sh: $venv is not a Python 3.11 environment; remove it and run again" >&2
    exit 1
fi

# Everything that decides what gets installed; reinstall only when it changes.
want="$(cat requirements.txt requirements-dev.txt setup.py setup.cfg | sha256sum | cut -d' ' -f1)"
installed=0
if ! { [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x "$venv/bin/gripper-sim" ] \
    && "$venv/bin/python" -c 'import gripper_sim' >/dev/null 2>&1; }; then
    echo "setup.sh: installing requirements-dev.txt and gripper_sim (editable) into .venv"
    pip=("$venv/bin/python" -m pip --disable-pip-version-check)
    "${pip[@]}" install --quiet --upgrade pip
    "${pip[@]}" install --quiet -r requirements-dev.txt
    "${pip[@]}" install --quiet --no-deps -e .
    for exe in gripper-sim sim_node grasp_controller recorder; do
        if [ ! -x "$venv/bin/$exe" ]; then
            echo "setup.sh: $venv/bin/$exe was not installed" >&2
            exit 1
        fi
    done
    echo "$want" > "$stamp"
    installed=1
fi

# tf2_msgs and control_msgs are no wheels: build them from interfaces/ into .venv, once
# (returns at once when they import and were built from the current definitions).
"$venv/bin/python" scripts/build_interfaces.py
if [ "$installed" = 1 ]; then
    echo "setup.sh: .venv ready"
fi
