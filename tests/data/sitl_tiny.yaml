# A small, quick mission for the end-to-end --sitl test: four quadrotors over a 200 m square
# split 2/1/1 over three circles. A fleet-size hint makes the first curve feasible; the
# windows follow the mission's scale (a 216 m curve), so a run takes about three simulated
# minutes.
name: sitl_tiny
origin: {lat_deg: 47.3977, lon_deg: 8.5456, alt_m: 488.0}

area:
  enu_m: [[-100, -100], [100, -100], [100, 100], [-100, 100]]

vehicle:
  frame: copter
  min_speed_m_s: 0.0
  cruise_speed_m_s: 8.0
  max_speed_m_s: 14.0
  max_yaw_rate_deg_s: 90.0
  speed_up_factor: 1.5

radar:
  range_m: 60.0
  sigma_m: 0.5
gps:
  sigma_m: 0.5

ata:
  direction: ccw
  min_spacing_m: 15.0
  fleet_size_hint: 4

subtasks:
  - id: north
    count: 2
    priority: 1
    circle: {center_m: [0, 55], radius_m: 25}
  - id: south_west
    count: 1
    priority: 2
    circle: {center_m: [-55, -50], radius_m: 20}
  - id: south_east
    count: 1
    priority: 3
    circle: {center_m: [55, -50], radius_m: 20}

simulation:
  altitude_m: 30.0
  altitude_layer_m: 3.0
  min_separation_m: 10.0   # two thirds of ata.min_spacing_m
  noise: false
  radar_rate_hz: 10.0
  telemetry_rate_hz: 10.0
