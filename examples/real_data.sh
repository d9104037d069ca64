#!/usr/bin/env bash
# The real-data tutorial (docs/tutorial-real-data.md), run on the small GLORYS subset that ships in
# tests/data: a CMEMS file → prep → a scenario for a box of it → plan → GeoJSON waypoints and a map.
#
#   examples/real_data.sh [OUT_DIR] [GLORYS.nc]      (default: real-data/ and tests/data/glorys_na_2012.nc)
#
# AUVPLAN names the command line (default: auvplan; e.g. AUVPLAN="python -m auvplan"). Rerunning
# replaces what an earlier run wrote in OUT_DIR. Takes about 20 s on a loaded 2-core CPU.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${1:-real-data}
data=${2:-$here/tests/data/glorys_na_2012.nc}
read -r -a auvplan <<< "${AUVPLAN:-auvplan}"
mkdir -p "$out/paths"

# 1. What is in the file: thetao, uo, vo on time × depth × latitude × longitude (int16 packed).
"${auvplan[@]}" info "$data"

# 2. The planning field: 21 frames 6 h apart from the file's first time stamp (this subset has only
#    two frames, a year apart, so prep warns that the frames in between are blends of two distant
#    states; a real download of 6-hourly or daily frames over the window does not).
"${auvplan[@]}" prep "$data" -o "$out/field.nc" --overwrite

# 3. A scenario for a box north of Scotland: starts in water along one edge, checked against the
#    field's land and seabed, heading across the box, one AUV per 100 km of water along the edge.
"${auvplan[@]}" scenario "$out/north-of-scotland.yaml" --new --field "$out/field.nc" --lon -8,-1 --lat 55,60 --overwrite

# 4. Paths from two planners that need no training, with GeoJSON waypoints beside paths.nc.
for planner in greedy lawnmower; do
    "${auvplan[@]}" plan --field "$out/field.nc" --scenario "$out/north-of-scotland.yaml" --planner "$planner" \
        -o "$out/paths/$planner.nc" --format geojson --overwrite
done

# 5. The map: the tracks over the field at the AUVs' layer, land and the box drawn
#    ($out/map/paths_north-of-scotland.png), with the path metrics in $out/map/report.md.
"${auvplan[@]}" report "$out/paths" "$out/field.nc" -o "$out/map" --overwrite
