#!/usr/bin/env bash
# The whole test suite: set up .venv, then ruff (lint and format), mypy and pytest (extra arguments go to
# pytest). ROS 2 traffic stays on loopback, in a domain derived from this shell's PID.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=$((100 + $$ % 100))

status=0
echo "== ruff check ."
.venv/bin/ruff check . || status=1
echo "== ruff format --check ."
.venv/bin/ruff format --check . || status=1
echo "== mypy gripper_sim"
.venv/bin/mypy gripper_sim || status=1
echo "== pytest (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)"
.venv/bin/pytest "$@" || status=1
exit "$status"
