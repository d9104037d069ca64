# table4-info.yaml with the exact r_info (issue #22): each sample is paid the drop of the prior ensemble's error
# variance that the serial square-root update brings given every sample the fleet took before it (the score
# info-greedy and info-rollout plan with), instead of the fast tables' approximation (rewards.info_score: tables,
# the default). Needs a field prepped with --ensemble; costs 39 MiB of anomalies per environment on the demo's field.
name: table4-info-serial
description: Five AUVs from the eastern edge, with currents, sampling reward r_info by the exact serial update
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
  k_collab: 0.0
  sampling: info
  current_factor: false
  info_score: serial
