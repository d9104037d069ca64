# The paper's Table 6 fleet of 7 AUVs (Section 4.5), without currents (Table 7, first row).
name: fleet7-nocurrents
description: Seven AUVs from the eastern edge, no currents (paper Table 6)
currents: false
fleet:
  speed_kmh: 7.0
  heading_deg: 180.0
  starts:
  - - 117.0
    - 15.5
    - 30
  - - 117.0
    - 16.5
    - 26
  - - 117.0
    - 17.5
    - 22
  - - 117.0
    - 18.5
    - 18
  - - 117.0
    - 19.5
    - 14
  - - 117.0
    - 15.5
    - 18
  - - 117.0
    - 17.5
    - 14
