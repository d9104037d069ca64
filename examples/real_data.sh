#!/usr/bin/env bash
# The real-data tutorial (docs/tutorial-real-data.md), run on the small GLORYS subset that ships in
# tests/data: a CMEMS file → an ensemble → prep → a scenario for a box of it → plan (info-rollout too) → GeoJSON
# waypoints, an assimilation of the samples and maps.
#
#   examples/real_data.sh [OUT_DIR] [GLORYS.nc]      (default: real-data/ and tests/data/glorys_na_2012.nc)
#
# AUVPLAN names the command line (default: auvplan; e.g. AUVPLAN="python -m auvplan"). Rerunning
# replaces what an earlier run wrote in OUT_DIR. Takes about 40 s of CPU (more on a loaded machine).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${1:-real-data}
data=${2:-$here/tests/data/glorys_na_2012.nc}
read -r -a auvplan <<< "${AUVPLAN:-auvplan}"
mkdir -p "$out/paths" "$out/analysis"

# 1. What is in the file: thetao, uo, vo on time × depth × latitude × longitude (int16 packed).
"${auvplan[@]}" info "$data"

# 2. A prior ensemble from the one deterministic product: 16 smooth random perturbations of it
#    (correlated over 150 km, about 3 of this subset's cells; amplitude by depth from the product's own
#    variability), at the field's 21 frames. It is what the value of information and the assimilation need.
"${auvplan[@]}" ensemble "$data" -o "$out/ensemble.nc" --members 16 --length-km 150 --overwrite

# 3. The planning field: 21 frames 6 h apart from the file's first time stamp (this subset has only
#    two frames, a year apart, so prep warns that the frames in between are blends of two distant
#    states; a real download of 6-hourly or daily frames over the window does not), with the
#    ensemble's tables of the value of information.
"${auvplan[@]}" prep "$data" -o "$out/field.nc" --ensemble "$out/ensemble.nc" --overwrite

# 4. A scenario for a box north of Scotland: starts in water along one edge, checked against the
#    field's land and seabed, heading across the box, one AUV per 100 km of water along the edge.
"${auvplan[@]}" scenario "$out/north-of-scotland.yaml" --new --field "$out/field.nc" --lon -8,-1 --lat 55,60 --overwrite

# 5. Paths from three planners that need no training, with GeoJSON waypoints beside paths.nc:
#    info-rollout plans on the ensemble's value of information.
for planner in greedy lawnmower info-rollout; do
    "${auvplan[@]}" plan --field "$out/field.nc" --scenario "$out/north-of-scotland.yaml" --planner "$planner" \
        -o "$out/paths/$planner.nc" --format geojson --overwrite
done

# 6. The assimilation of info-rollout's samples (the product's own values along the tracks, with 0.1 °C
#    noise: samples withheld from the prior, whose members scatter around the product) into the ensemble.
"${auvplan[@]}" assimilate --prior "$out/ensemble.nc" --obs "$out/paths/info-rollout.nc" -o "$out/analysis/analysis.nc" \
    --method letkf --localization-km 150 --overwrite

# 7. The maps: the tracks over the field at the AUVs' layer, land and the box drawn
#    ($out/map/paths_north-of-scotland.png), the analysis increment ($out/map/increment_analysis.png),
#    with the path metrics in $out/map/report.md.
"${auvplan[@]}" report "$out/paths" "$out/analysis" "$out/field.nc" -o "$out/map" --overwrite
