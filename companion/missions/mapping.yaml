# The cooperative mapping mission of one UAV, as CxBR contexts (thesis 2.3.3 and 4.3).
# Behaviours are classes in companion/missions/mapping.py (REGISTRY); everything else is here.
# Format: companion/cxbr/loader.py; concepts and the fact contract: docs/cxbr.md.
mission: mapping
description: >
  Wait on the ground for the team, take off, explore frontiers with the team (select, transit,
  scan), wait when no frontier is free, come home when the map is done, the battery runs low or
  the team link stays down, land.

parameters:
  cruise_alt_m: 120.0        # flight altitude above home (the world's flight_altitude_m)
  alt_tolerance_m: 3.0       # how close to cruise altitude counts as "at altitude"
  speed_m_s: 8.0             # cruise ground speed
  scan_yaw_rate_deg_s: 45.0  # turn rate of the sensor sweep at a frontier
  scan_s: 8.0                # duration of the sweep (one full turn at 45 deg/s)
  low_battery: 0.20          # below this charge fraction, go home whatever the distance
  link_timeout_s: 30.0       # team link down this long: give up and go home
  base_radius_m: 2.0         # horizontal distance to home that counts as over the base: under half
                             # the SITL's 5 m spawn spacing, so a UAV never starts to land over a teammate's home

facts:                       # input facts, with their values before the first telemetry
  armed: false               # MAVLink HEARTBEAT base_mode has MAV_MODE_FLAG_SAFETY_ARMED
  in_air: false              # EXTENDED_SYS_STATE landed_state is TAKEOFF, IN_AIR or LANDING
  altitude_m: 0.0            # height above home (GLOBAL_POSITION_INT.relative_alt)
  battery: 1.0               # remaining charge fraction 0..1 (SYS_STATUS.battery_remaining / 100)
  distance_to_base_m: 0.0    # horizontal distance to the launch point
  vehicle_lost: false        # no autopilot heartbeat within its timeout
  link_ok: true              # the team link (Zenoh) is up
  link_lost_s: 0.0           # how long the team link has been down (0 while up)
  team_done: false           # the team declared the map complete
  team_ready: false          # every teammate is on the team link, or the wait for them is over (companion/team_start.py)
  launch_clear: true         # no teammate climbing near this UAV's column (companion/launch_spacing.py)
  land_clear: true           # no teammate below flying through this UAV's column (companion/landing_spacing.py)
  frontier_available: true   # the team decision has a frontier this agent may claim
  goal_selected: false       # this agent holds a claimed frontier with a planned path
  goal_reached: false        # the vehicle arrived at the claimed frontier
  scan_done: false           # the sweep at the frontier is finished

rules: |
  (defrule battery-reserve "keep enough charge to fly home: 15 % plus 1 % per 100 m from base"
      (in_air TRUE) (battery ?charge) (distance_to_base_m ?d)
      (test (< ?charge (+ 0.15 (* ?d 0.0001))))
      =>
      (assert (battery_reserve_reached TRUE)))

objective:
  done: "active_context == 'Done' and team_done"
  failed: "vehicle_lost or (active_context == 'Done' and not team_done)"

default: Preflight

transitions:                 # ordered: emergencies first
  Preflight: [Launch]
  Launch: [LowBattery, LostLink, ReturnToBase, Explore, AwaitFrontier]
  Explore: [LowBattery, LostLink, ReturnToBase, AwaitFrontier]
  AwaitFrontier: [LowBattery, LostLink, ReturnToBase, Explore]
  LostLink: [LowBattery, ReturnToBase, Explore, AwaitFrontier]
  ReturnToBase: [Land]
  LowBattery: [Land]
  Land: [Done]

contexts:
  Preflight:
    behaviour: preflight

  Launch:
    behaviour: launch
    params: {alt_m: $cruise_alt_m}
    sentinels:
      team_up: team_ready or in_air

  Explore:
    behaviour: explore
    sentinels:
      frontier_ready: >-
        in_air and altitude_m >= cruise_alt_m - alt_tolerance_m and frontier_available
        and link_ok and not team_done and launch_clear
    sub_contexts:
      default: SelectFrontier
      transitions:
        SelectFrontier: [Transit]
        Transit: [Scan, SelectFrontier]
        Scan: [SelectFrontier]
      contexts:
        SelectFrontier:
          behaviour: select_frontier
          sentinels:
            scanned: scan_done
            claim_lost: not goal_selected
        Transit:
          behaviour: transit
          params: {alt_m: $cruise_alt_m, speed_m_s: $speed_m_s}
          sentinels:
            goal_claimed: goal_selected and not goal_reached and not scan_done
        Scan:
          behaviour: scan
          params: {yaw_rate_deg_s: $scan_yaw_rate_deg_s, duration_s: $scan_s}
          sentinels:
            at_goal: goal_reached and not scan_done

  AwaitFrontier:
    behaviour: hold
    sentinels:
      starved: >-
        in_air and altitude_m >= cruise_alt_m - alt_tolerance_m and not frontier_available
        and link_ok and not team_done and launch_clear

  LostLink:
    behaviour: hold
    sentinels:
      link_down: in_air and not link_ok

  ReturnToBase:
    behaviour: return_to_base
    params: {alt_m: $cruise_alt_m, speed_m_s: $speed_m_s}
    sentinels:
      map_done: in_air and team_done
      link_timeout: in_air and not link_ok and link_lost_s >= link_timeout_s

  LowBattery:
    behaviour: return_to_base
    params: {alt_m: $cruise_alt_m, speed_m_s: $speed_m_s}
    sentinels:
      battery_floor: in_air and battery <= low_battery
      reserve: {inferred: battery_reserve_reached}

  Land:
    behaviour: land
    sentinels:
      over_base: in_air and distance_to_base_m <= base_radius_m and land_clear

  Done:
    behaviour: done
    sentinels:
      landed: not in_air and not armed
