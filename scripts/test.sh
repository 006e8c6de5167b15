#!/usr/bin/env bash
# The test command: set up (idempotent), colcon build, colcon test, colcon test-result.
# Exits non-zero on any failure, and when no test ran.
#   scripts/test.sh                 # the whole suite
#   scripts/test.sh -k barrier      # extra arguments go to pytest
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
# Keep test traffic on this machine and off any robot's DDS domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 30 + $$ % 70 ))}
export ROS_PYTHON_CHECK_FIELDS=1
# shellcheck disable=SC1091
source scripts/env.sh || exit 1

rm -rf build/cdr_control/test_results
pytest_args=(-p no:cacheprovider -o "junit_family=xunit2")
if [ "$#" -gt 0 ]; then
    pytest_args+=("$@")
fi
status=0
colcon --log-base log test --base-paths . --build-base build --install-base install \
    --event-handlers console_direct+ --return-code-on-test-failure \
    --pytest-args "${pytest_args[@]}" || status=$?

summary=$(colcon test-result --test-result-base build --verbose 2>&1) || status=$?
echo "$summary"
total=$(echo "$summary" | sed -n 's/^Summary: \([0-9]*\) tests.*/\1/p' | tail -n 1)
if [ -z "$total" ] || [ "$total" -eq 0 ]; then
    echo "test.sh: error: no test ran" >&2
    exit 1
fi
if [ "$status" -ne 0 ]; then
    echo "test.sh: FAILED (exit $status)" >&2
    exit "$status"
fi
echo "test.sh: all $total tests passed"
