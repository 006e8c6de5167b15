#!/usr/bin/env bash
# The main job: run the cdr_control nodes as processes against the simulated plant, no launch
# files. Sets the environment up (idempotent), builds, then runs the orchestrator:
#     scripts/sim.sh                          # the default cross-domain mission
#     scripts/sim.sh --scenario case1 --guidance los --real-time-factor 2 --headless
#     scripts/sim.sh --scenario my_mission.yaml --out runs/try1
#     scripts/sim.sh --help                   # every option
# Each run leaves a folder (default runs/<timestamp>-<scenario>/) with the node logs, the
# recorded topics (topics.mcap, csv/), summary.json and the plots. The exit code is 0 only
# when the mission was completed (1 not completed, 2 bad options, 3 a node failed,
# 130/143 interrupted).
# Environment: CDR_SKIP_BUILD=1 skips the colcon build; CDR_LIBEXEC=<dir> (set before the
# call) runs the executables of that install instead of `ros2 run` / install/.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
for arg in "$@"; do
    if [ "$arg" = "-h" ] || [ "$arg" = "--help" ]; then
        export CDR_SKIP_BUILD=1 CDR_QUIET=1
    fi
done
caller_libexec=${CDR_LIBEXEC:-}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
# shellcheck disable=SC1091
source scripts/env.sh || exit 1
extra=()
if [ -n "$caller_libexec" ]; then
    extra=(--exe-dir "$caller_libexec")
fi
export CDR_PROG="scripts/sim.sh"
exec python -m cdr_sim.run_mission "${extra[@]}" "$@"
