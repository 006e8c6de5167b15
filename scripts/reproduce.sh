#!/usr/bin/env bash
# Reproduce the paper's tables and figures with this project's code (no ROS needed):
#     scripts/reproduce.sh                         # writes runs/reproduce/
#     scripts/reproduce.sh --out /tmp/rep          # another folder
#     scripts/reproduce.sh --monte-carlo 1000      # plus the Monte Carlo study
#     scripts/reproduce.sh --help                  # every option
# Writes results.json (the paper's Table 2 / Table 3 rows and the control-scenario figures,
# ours beside the paper's), results.md (the tables side by side and their reading) and the
# PNG equivalents of the paper's Figures 6-19. Sets the environment up with scripts/env.sh
# (idempotent) but does not build: the study runs the Python modules of this source tree.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
export CDR_SKIP_BUILD=1
# shellcheck disable=SC1091
source scripts/env.sh || exit 1
# The source tree first, so an older install space never shadows the modules.
export PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}"
export MPLBACKEND=Agg
exec python -m cdr_sim.reproduce "$@"
