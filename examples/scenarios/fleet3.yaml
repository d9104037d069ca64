# The paper's Table 6, three AUVs (Section 4.5), with currents.
name: fleet3
description: Three AUVs from the eastern edge, with currents (paper Table 6)
currents: true
fleet:
  speed_kmh: 7.0
  heading_deg: 180.0
  starts:
    - [117.0, 19.5, 30]
    - [117.0, 17.5, 26]
    - [117.0, 15.5, 22]
