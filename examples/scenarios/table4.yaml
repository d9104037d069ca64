# The paper's Table 4: five AUVs with currents (Section 4.3, scenario 2), entering from the east edge.
name: table4-currents
description: Five AUVs from the eastern edge, with currents (paper Table 4)
currents: true
fleet:
  speed_kmh: 7.0
  heading_deg: 180.0    # west
  starts:
    - [117.0, 16.0, 28]
    - [117.0, 16.8, 26]
    - [117.0, 17.5, 24]
    - [117.0, 18.6, 26]
    - [117.0, 19.5, 28]
rewards:
  d_min_km: 10.0
  k_collab: 0.01
