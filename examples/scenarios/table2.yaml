# The paper's Table 2: five AUVs, no currents (Section 4.2, scenario 1).
# Starts are [lon, lat, layer] with the paper's 1-based layers; they enter from the west edge.
name: table2-no-currents
description: Five AUVs from the western edge, no currents (paper Table 2)
currents: false
fleet:
  speed_kmh: 7.0
  heading_deg: 0.0      # east
  starts:
    - [112.4, 15.9, 5]
    - [112.4, 16.5, 10]
    - [112.4, 17.5, 15]
    - [112.4, 18.5, 20]
    - [112.4, 19.5, 25]
rewards:
  d_min_km: 10.0
  k_collab: 0.01
