#!/usr/bin/env bash
# The main job: the cross-domain sim-in-the-loop mission. Until the sim-in-the-loop work
# lands this only sets up, builds and runs the plant node for --duration seconds.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
duration=10
while [ "$#" -gt 0 ]; do
    case "$1" in
        --duration) duration="$2"; shift 2 ;;
        *) echo "sim.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
# shellcheck disable=SC1091
source scripts/env.sh || exit 1
timeout -s INT "$duration" "$CDR_LIBEXEC/plant" --ros-args --params-file config/ground.yaml || true
