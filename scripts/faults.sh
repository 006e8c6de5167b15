#!/usr/bin/env bash
# The full fault suite (the long version of what colcon test runs short):
#   - bad parameters on every executable (test/test_bad_params.py);
#   - the node fuzzer with the long hypothesis profile (CDR_FUZZ_PROFILE=full: 400 examples);
#   - the barrier edge tests (test/test_barrier_edge.py);
#   - every fault of cdr_sim.faults.SUITES['full'] on its own on the cross-domain mission
#     (odometry dropouts of 0.5 s and 5 s on the ground and on the water, delay and reorder
#     bursts, each node killed and restarted on the ground and on the water, plant restarts,
#     lasting clock jumps, a terrain flap on the shore line, the flight controller restarted
#     over MAVLink), then the short suite, then a 5-minute soak.
#     scripts/faults.sh                 # everything (about 30-40 minutes on two cores)
#     scripts/faults.sh -k water        # extra arguments go to pytest
# The run folders (faults.json, the recordings, the logs) stay in runs/faults-<timestamp>/.
# Environment: CDR_SKIP_BUILD=1 skips the colcon build; CDR_LIBEXEC=<dir> runs the
# executables of that install.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
caller_libexec=${CDR_LIBEXEC:-}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
# shellcheck disable=SC1091
source scripts/env.sh || exit 1
if [ -n "$caller_libexec" ]; then
    # test/conftest.py finds the executables through AMENT_PREFIX_PATH.
    export AMENT_PREFIX_PATH="$(dirname "$(dirname "$caller_libexec")"):${AMENT_PREFIX_PATH:-}"
fi
out="runs/faults-$(date +%Y%m%d-%H%M%S)"
mkdir -p "$out"
export CDR_FUZZ_PROFILE=full CDR_FAULTS_FULL=1 CDR_FAULTS_OUT="$out"
export ROS_PYTHON_CHECK_FIELDS=1
echo "faults: run folders in $out" >&2
status=0
python -m pytest -p no:cacheprovider -q -s test/test_bad_params.py test/test_fuzz_nodes.py \
    test/test_barrier_edge.py test/test_faults_mission.py "$@" 2>&1 | tee "$out/pytest.log" \
    || status=$?
if [ "$status" -ne 0 ]; then
    echo "faults: FAILED (exit $status); reports in $out/*/faults.json" >&2
    exit "$status"
fi
echo "faults: every check held; reports in $out/*/faults.json" >&2
