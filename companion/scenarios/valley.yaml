# valley mapping mission: the whole bundled world 'valley' (the thesis-like 2.5 km valley: ridges, passes, lakes, roads, buildings).
# Scenario format: docs/companion.md. The companions read this file and nothing of the world;
# 'world' tells `skyscout run` which world the SITL flies (a bundled name or a folder).
schema: 1
name: valley-mapping
world: valley
team: team
area:
  origin: {lat: 28.6024, lon: -81.2001, alt_m: 30.0}   # the world's top-left corner
  bounds_m: {x_min: 0, y_min: 0, x_max: 2500, y_max: 2500}
cell_size_m: 5
flight_altitude_m: 120
sensor_range_m: 60      # the SITL's SIM_RANGE_M
speed_m_s: 10
climb_speed_m_s: 6      # the climb to cruise: PX4 MPC_Z_V_AUTO_UP (3 by default), set by each companion
agents: 2
planner:
  selection: utility
  allocation: ours
  strategy: coverage   # boustrophedon lanes per agent, then a frontier clean-up (docs/planning.md)
time_limit_s: 10800   # 3 h: one UAV maps valley in 6,600-7,200 s
