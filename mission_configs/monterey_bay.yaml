# The paper's reference scenario (Section IV), scaled so a lockstep run takes seconds:
# an unknown number of small fixed-wing aircraft scattered over the mouth of Monterey Bay
# split over four closed surveillance trajectories along the coast and the bay entrance,
# taking 3/8, 1/4, 1/4 and 1/8 of the fleet (12/8/8/4 of 32 aircraft).
#
# This is the compact version: the scenario's layout in miniature (a 2.6 km x 2 km area), on
# open water at the mouth of the bay. The same scenario at the bay's full size, along the real
# coast, is mission_configs/monterey_bay_full.yaml (slow to simulate).
#
# Where it is. The mouth of Monterey Bay runs from Point Santa Cruz (Lighthouse Field State
# Beach, 36.9519 N, 122.0283 W) to Point Pinos (the Point Pinos light, 36.6334 N, 121.9338 W).
# The origin, 36.79 N, 121.955 W, is 2.2 km inside that line, half way along it. The nearest
# shore is 14 km away: the Salinas River mouth (Salinas River State Beach, 36.7831 N,
# 121.7956 W) 14.2 km east, Moss Landing State Beach (36.8136 N, 121.7906 W)
# 14.9 km east, Sunset State Beach (36.8868 N, 121.8325 W) 15.3 km north-east, Point Pinos
# 17.5 km south, Point Santa Cruz 19 km north-west, Capitola Wharf (36.9700 N, 121.9533 W)
# 20 km north. No vertex is more than 1.7 km from the origin, so the whole area is open water
# with at least 12 km to spare; it lies inside the area of monterey_bay_full.yaml.
#
# Airframe: a 2-3 m span electric survey plane (Skywalker X8 class): stall margin at 14 m/s,
# cruise 18 m/s, dash 28 m/s, yaw rate 0.3 rad/s (a 40 degree bank at 27 m/s), so the
# minimum turn radius v_max / w_max is 93 m; planned curves keep 1.2x that.
# Radar: a small FMCW detect-and-avoid radar with a 150 m range for a 2 m aircraft,
# 3 m range noise; GPS 1.5 m (single-band GNSS).
name: monterey_bay
origin: {lat_deg: 36.79, lon_deg: -121.955, alt_m: 0.0}

area:
  # The bay entrance. Exactly one of:
  #   enu_m: [[east, north], ...]              metres, each within 100 km of the origin
  #   latlon_deg: [[lat, lon], ...]            degrees
  #   plan: site.plan                          QGroundControl: the file's one inclusion fence polygon,
  #   plan: {file: site.plan, polygon: 0}        or the one chosen
  #   kml: {file: site.kml, name: Area}        Google Earth: a Placemark's Polygon (or index: N)
  #   geojson: {file: site.geojson, id: area}  a Feature's Polygon (or name: ..., index: N)
  # Files are relative to this one; what they hold enters the mission hash, so copy them along.
  # Here: the pentagon (east, north) = (-1300, -1000), (1100, -1000), (1300, -750), (1300, 1000),
  # (-1300, 1000) metres about the origin, written in degrees (to 1e-6 degree, 0.1 m).
  latlon_deg: [[36.780988, -121.969563], [36.780988, -121.942677], [36.783241, -121.940436],
               [36.79901, -121.940433], [36.79901, -121.969567]]

# Optional: where the fleet is when the trigger's start time comes, inline (enu_m or
# latlon_deg), inside the area. Step 2's first window is then sized from its farthest point
# (and the subtask trajectories', for a re-trigger on station) instead of the area's; the
# simulators start the fleet there unless simulation.scatter says otherwise.
#   launch: {enu_m: [[-1200, -900], [1000, -900], [1200, -700], [1200, 900], [-1200, 900]]}

vehicle:
  frame: plane
  min_speed_m_s: 14.0
  cruise_speed_m_s: 18.0
  max_speed_m_s: 28.0
  max_yaw_rate_deg_s: 17.2
  speed_up_factor: 1.5
  # How fast the autopilot moves its speed setpoint to a new command (default: at once). PX4
  # fixed wings slew their airspeed setpoint at 1 m/s^2: say so, or each aircraft reads its
  # slews as wind (ata-companion --sitl --autopilot px4 sets it for its run).
  #   speed_slew_m_s2: 1.0

radar:
  range_m: 150.0
  sigma_m: 3.0
  elevation_fov_deg: 40.0     # the beam covers +-20 deg of elevation: neighbours must fly near level
altitude:
  # Metres above home. On the common curves and on station every aircraft flies at curve_m
  # (band_m: how far apart two may still be in height; aircraft 75 m apart see +-27 m); where
  # paths cross (to the curve, to the subtasks) each keeps its own layer above it, by system id.
  curve_m: 120.0
  band_m: 10.0
  layer_m: 5.0
  layers: 8
gps:
  sigma_m: 1.5

ata:
  direction: ccw
  # After a failed curve the next is L_k * min_spacing_m / radar.range_m long: if L_k was too
  # long for the fleet (L_k > n d_s), the next spacing still exceeds min_spacing_m, the
  # closest spacing at which this radar counts the fleet reliably.
  min_spacing_m: 75.0
  shrink: geometric
  # Operators know the fleet has at least 20 aircraft: start on 0.9 * 20 * d_s = 2700 m
  # instead of the largest curve (8.2 km, too long for fewer than 58 aircraft).
  fleet_size_hint: 20
  # Fixed wings: the wind the spacing windows are planned for (default 0, still air). In 5 m/s
  # this airframe holds 19-23 m/s over the ground at every heading, where still air gives
  # 18-27, so Step 3 closes gaps at 4/9 the rate; planning for it makes the windows that much
  # longer (a fleet in a wind it was not planned for mostly flies its first curve twice).
  # Refused if the airframe holds no common ground speed in it.
  #   planning_wind_m_s: 5.0

# Each subtask: a unique id; exactly one of fraction (of the fleet) and count (aircraft);
# a priority (distinct, lower served first; default: the list order); exactly one trajectory:
#   racetrack: {center_m: [east, north], length_m, radius_m, heading_deg}  (or center_latlon_deg: [lat, lon])
#   circle: {center_m: [east, north], radius_m}                            (or center_latlon_deg)
#   enu_m, latlon_deg, plan, kml or geojson, as for the area; a .plan circle ({file, circle: N})
#   becomes the same trajectory as circle:, a KML or GeoJSON LineString a closed trajectory.
# Every block rejects unknown keys, naming the nearest known one. To check the plan on a map:
#   ata-companion export --config FILE --format kml|plan|geojson --out FILE
subtasks:
  - id: moss_landing_coast   # middle right, the largest share
    fraction: 3/8
    priority: 1
    racetrack: {center_latlon_deg: [36.79, -121.946037], length_m: 700, radius_m: 170, heading_deg: 90}   # 800 m east
  - id: north_coast          # top curve (Santa Cruz side)
    fraction: 1/4
    priority: 2
    racetrack: {center_latlon_deg: [36.796308, -121.955], length_m: 900, radius_m: 140, heading_deg: 0}     # 700 m north
  - id: bay_entrance_west    # middle left
    fraction: 1/4
    priority: 3
    racetrack: {center_latlon_deg: [36.79, -121.964523], length_m: 500, radius_m: 140, heading_deg: 90}  # 850 m west
  - id: monterey_harbor      # bottom curve
    fraction: 1/8
    priority: 4
    racetrack: {center_latlon_deg: [36.783872, -121.955], length_m: 500, radius_m: 130, heading_deg: 0}     # 680 m south

simulation:
  # Only the simulators read this block (the lockstep harness and ata-sitl, through one world
  # builder), so a seed is the same flight in both. Every key is optional; defaults shown.
  altitude_m: 130.0           # where aircraft 1 is at t0 (default 50)
  altitude_layer_m: 5.0       # aircraft i flies altitude_m + (i - 1) * altitude_layer_m (default 0)
  # where aircraft start (default: the area); here metres about the origin, 100 m inside the area
  scatter: {enu_m: [[-1200, -900], [1000, -900], [1200, -700], [1200, 900], [-1200, 900]]}
  min_separation_m: 50.0      # no two aircraft start closer (default 0)
  noise: false                # true: the sensor noise below (the --noise switch)
  sensor_noise:               # what noise means; defaults: the fleet's sensor model above
    gps_sigma_m: 1.5          # default gps.sigma_m
    radar_range_sigma_m: 3.0  # default radar.sigma_m
    radar_bearing_sigma_deg: 0.5
    radar_miss_probability: 0.02
  tick_hz: 20.0               # ata-sitl's physics steps per simulated second (the lockstep harness steps once per control period)
  radar_rate_hz: 10.0         # radar scans per simulated second (default 10)
  telemetry_rate_hz: 10.0     # ata-sitl's default stream rate (default 10)
  # faults: [sensors, wind]   # fault profiles every shell flies unless --faults names others (docs/faults.md; default none)
