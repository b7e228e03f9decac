#!/usr/bin/env bash
# Set up .venv, then run gripper-sim. Without arguments: the main job on the built-in
# reference hand, `gripper-sim demo --out results/demo`.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
if [ "$#" -eq 0 ]; then
    set -- demo --out results/demo
fi
exec .venv/bin/gripper-sim "$@"
