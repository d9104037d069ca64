# The paper's Table 6 fleet of 3 AUVs (Section 4.5), without currents (Table 7, first row).
name: fleet3-nocurrents
description: Three AUVs from the eastern edge, no currents (paper Table 6)
currents: false
fleet:
  speed_kmh: 7.0
  heading_deg: 180.0
  starts:
  - - 117.0
    - 19.5
    - 30
  - - 117.0
    - 17.5
    - 26
  - - 117.0
    - 15.5
    - 22
