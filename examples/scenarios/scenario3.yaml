# Scenario 3 (Section 4.4): the Table 4 fleet with currents among static and dynamic obstacles.
# The paper does not list its obstacles; these are ours (docs/interpretations.md). Spheres and
# boxes sit on the thermocline layers (15-30) next to the strongest gradients of the seed-0
# synthetic ocean (114.0 E 17.0-17.5 N, 115.5 E 16.0 N, 116 E 18.5 N), so a planner that
# chases gradients must steer around them; a thin wall tests the segment collision check;
# two vessels (dynamic boxes) cross the fleet's way.
name: scenario3-currents-obstacles
description: Table 4 fleet with currents, static spheres and cuboids, and moving cuboids
currents: true
fleet:
  speed_kmh: 7.0
  heading_deg: 180.0
  starts:
    - [117.0, 16.0, 28]
    - [117.0, 16.8, 26]
    - [117.0, 17.5, 24]
    - [117.0, 18.6, 26]
    - [117.0, 19.5, 28]
rewards:
  d_min_km: 10.0
  k_collab: 0.01
obstacles:
  spheres:
    - {centre: [114.0, 17.2, 20], radius_km: 25.0}
    - {centre: [116.0, 18.5, 24], radius_km: 20.0}
  cuboids:
    - {lon: [115.3, 115.6], lat: [15.8, 16.4], layers: [15, 26]}
    - {lon: [113.0, 113.05], lat: [18.0, 19.0], layers: [1, 26]}   # a thin wall
  dynamic:
    - {lon: [116.0, 116.3], lat: [16.5, 16.8], layers: [20, 30], velocity_kmh: [-3.0, 0.5]}
    - {lon: [114.5, 114.8], lat: [19.0, 19.3], layers: [1, 12], velocity_kmh: [0.0, -2.0]}
