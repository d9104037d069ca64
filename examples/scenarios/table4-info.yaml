# Table 4's fleet (five AUVs from the eastern edge, with currents), rewarded for the value of
# information of each sample (issue #13): the field must be prepped with --ensemble.
name: table4-info
description: Five AUVs from the eastern edge, with currents, sampling reward r_info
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
  sampling: info
