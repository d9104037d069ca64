#!/usr/bin/env bash
# The README's quick start (`make quickstart`): a tiny synthetic ocean → prep with the ensemble → a mission for a box
# of it → three planners → assimilate each path set, compared with random paths → the report.
#
#   examples/quickstart.sh [OUT_DIR]      (default: quickstart/)
#
# AUVPLAN names the command line (default: auvplan; e.g. AUVPLAN="python -m auvplan"). Rerunning replaces what an
# earlier run wrote in OUT_DIR. tests/test_quickstart.py runs this script and checks that the README shows its commands.
set -euo pipefail

out=${1:-quickstart}
read -r -a auvplan <<< "${AUVPLAN:-auvplan}"

# ------ the commands (the README shows these lines, with auvplan for "${auvplan[@]}" and quickstart for $out) ------
"${auvplan[@]}" synth "$out/ocean" --seed 0 --resolution 0.25 --layers 8 --members 16 --overwrite
"${auvplan[@]}" prep "$out/ocean/forecast.nc" --currents "$out/ocean/currents.nc" --ensemble "$out/ocean/ensemble.nc" \
    -o "$out/field.nc" --overwrite
mkdir -p "$out/paths"
"${auvplan[@]}" scenario "$out/mission.yaml" --new --field "$out/field.nc" --lon 112.5,116.5 --lat 15.5,19.5 --layer 3 --overwrite
"${auvplan[@]}" plan --field "$out/field.nc" --scenario "$out/mission.yaml" --planner random --truth "$out/ocean/truth.nc" \
    -o "$out/paths/random.nc" --overwrite
"${auvplan[@]}" plan --field "$out/field.nc" --scenario "$out/mission.yaml" --planner greedy --truth "$out/ocean/truth.nc" \
    -o "$out/paths/greedy.nc" --overwrite
"${auvplan[@]}" plan --field "$out/field.nc" --scenario "$out/mission.yaml" --planner info-greedy --truth "$out/ocean/truth.nc" \
    -o "$out/paths/info-greedy.nc" --overwrite
"${auvplan[@]}" assimilate --prior "$out/ocean/ensemble.nc" --truth "$out/ocean/truth.nc" --obs "$out/paths/random.nc" \
    --compare "$out/paths/greedy.nc" "$out/paths/info-greedy.nc" -o "$out/analysis.nc" --overwrite
"${auvplan[@]}" report "$out" -o "$out/report" --overwrite
# ------ end of the commands ------
echo "report: $out/report/report.md"
