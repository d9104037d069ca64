# Table 4's fleet (five AUVs from the eastern edge, with currents), rewarded for the value of
# information of each sample (issue #13): the field must be prepped with --ensemble.
# The information is paid on its own (issue #22): no (1 + r_cur) factor (the currents still carry
# the AUVs) and no distance term in r_collab (k_collab: 0; closer than d_min_km is still penalised),
# since r_info already pays less for water another AUV sampled. On three tuning oceans (synth seeds
# 201-203, lpf 32 members) info-greedy's analysis-RMSE gain over random paths was +3.9 % with
# Eq. 9's composition, +2.8 % without the current factor, +9.0 % without the distance term and
# +10.1 % without both (docs/history/information-reward-composition.md).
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
  k_collab: 0.0
  sampling: info
  current_factor: false
