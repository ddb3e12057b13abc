"""The world process: JSBSim vehicles, controllers, PX4-style autopilots, MAVLink, sensors."""
