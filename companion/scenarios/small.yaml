# small mapping mission: the whole bundled world 'small' (a 600 m × 600 m test world: two ridges with passes, a lake, two buildings).
# Scenario format: docs/companion.md. The companions read this file and nothing of the world;
# 'world' tells `skyscout run` which world the SITL flies (a bundled name or a folder).
schema: 1
name: small-mapping
world: small
team: team
area:
  origin: {lat: 28.6024, lon: -81.2001, alt_m: 30.0}   # the world's top-left corner
  bounds_m: {x_min: 0, y_min: 0, x_max: 600, y_max: 600}
cell_size_m: 5
flight_altitude_m: 120
sensor_range_m: 60      # the SITL's SIM_RANGE_M
speed_m_s: 10
climb_speed_m_s: 6      # the climb to cruise: PX4 MPC_Z_V_AUTO_UP (3 by default), set by each companion
agents: 2
planner:
  selection: utility
  allocation: ours
time_limit_s: 1800
