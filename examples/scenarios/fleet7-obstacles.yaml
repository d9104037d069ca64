# The paper's Table 6 fleet of 7 AUVs (Section 4.5), with currents and scenario 3's obstacles (Table 7, third row).
name: fleet7-obstacles
description: Seven AUVs from the eastern edge, with currents and the scenario-3 obstacles
  (paper Table 6)
currents: true
fleet:
  speed_kmh: 7.0
  heading_deg: 180.0
  starts:
  - [117.0, 15.5, 30]
  - [117.0, 16.5, 26]
  - [117.0, 17.5, 22]
  - [117.0, 18.5, 18]
  - [117.0, 19.5, 14]
  - [117.0, 15.5, 18]
  - [117.0, 17.5, 14]
obstacles:
  spheres:
  - centre: [114.0, 17.2, 20]
    radius_km: 25.0
  - centre: [116.0, 18.5, 24]
    radius_km: 20.0
  cuboids:
  - lon: [115.3, 115.6]
    lat: [15.8, 16.4]
    layers: [15, 26]
  - lon: [113.0, 113.05]
    lat: [18.0, 19.0]
    layers: [1, 26]
  dynamic:
  - lon: [116.0, 116.3]
    lat: [16.5, 16.8]
    layers: [20, 30]
    velocity_kmh: [-3.0, 0.5]
  - lon: [114.5, 114.8]
    lat: [19.0, 19.3]
    layers: [1, 12]
    velocity_kmh: [0.0, -2.0]
