#!/usr/bin/env bash
# Soak: the cross-domain mission again and again on the same node processes for a sim time,
# then a report of missions completed, bound violations, watchdog trips, non-finite values,
# crashes and the memory (RSS) and CPU of each node over time with a growth figure.
#     scripts/soak.sh                        # 1 h of sim time (3600 s) at real time
#     scripts/soak.sh --duration 600         # 10 minutes
#     scripts/soak.sh --duration 3600 --real-time-factor 1.5 --out runs/soak1
#     scripts/soak.sh --help                 # every option
# The run folder (default runs/soak-<timestamp>/) holds soak.json, soak.csv (the samples),
# memory.png, the recorded topics, summary.json and the node logs. Exit code 0 when every
# mission completed and no check failed (1 otherwise, 3 a node died, 130/143 interrupted).
# Environment: CDR_SKIP_BUILD=1 skips the colcon build; CDR_LIBEXEC=<dir> runs the
# executables of that install.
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
export CDR_PROG="scripts/soak.sh"
exec python -m cdr_sim.soak "${extra[@]}" "$@"
