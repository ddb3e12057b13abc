"""Every JSBSim property path the SITL reads or writes, declared once.

JSBSim's property tree is stringly typed: a misspelt path is silently created as a new, unused
node rather than raising. Keeping every path here (and nowhere else) means one file to check
against the property catalogue (``FGFDMExec.query_property_catalog``) when JSBSim or the
F450 model changes. Units are JSBSim's (feet, degrees, pounds); the vehicle wrapper converts
them to SI at the edge.

The F450 model (``aircraft/F450`` in the jsbsim wheel) numbers its engines in the order of
``Propulsion.xml``: 0 front right, 1 aft left, 2 front left, 3 aft right. Its FCS sums each
``fcs/cmd*_ext_nd`` input into that engine's ESC (clipped to [0, 1]); the model's own stability
loops are disengaged (``fcs/ScasEngage`` = 0), so the external inputs are the whole command
and the FCS is a pass-through (see ``ESC_COMMANDS``).
"""

from __future__ import annotations

from enum import IntEnum

# Initial conditions (written before run_ic).
IC_LAT_GEOD_DEG = "ic/lat-geod-deg"
IC_LON_DEG = "ic/long-gc-deg"  # geocentric and geodetic longitude are the same angle
IC_TERRAIN_ELEVATION_FT = "ic/terrain-elevation-ft"
IC_H_AGL_FT = "ic/h-agl-ft"
IC_PSI_TRUE_DEG = "ic/psi-true-deg"

# Integration schemes (FGPropagate's eIntegrateType values).
INTEGRATOR_ROTATIONAL_RATE = "simulation/integrator/rate/rotational"
INTEGRATOR_TRANSLATIONAL_RATE = "simulation/integrator/rate/translational"
INTEGRATOR_ROTATIONAL_POSITION = "simulation/integrator/position/rotational"
INTEGRATOR_TRANSLATIONAL_POSITION = "simulation/integrator/position/translational"


class Integrator(IntEnum):
    """JSBSim's integration methods (FGPropagate::eIntegrateType)."""

    NONE = 0
    RECT_EULER = 1
    TRAPEZOIDAL = 2
    ADAMS_BASHFORTH_2 = 3
    ADAMS_BASHFORTH_3 = 4


# Ground under the vehicle, fed every step (FGPropagate's terrain elevation, read by the
# default ground callback for gear contact).
TERRAIN_ELEVATION_ASL_FT = "position/terrain-elevation-asl-ft"

# State read every step.
LAT_GEOD_DEG = "position/lat-geod-deg"
LON_DEG = "position/long-gc-deg"
ALT_ASL_M = "position/h-sl-meters"
V_NORTH_FPS = "velocities/v-north-fps"
V_EAST_FPS = "velocities/v-east-fps"
V_DOWN_FPS = "velocities/v-down-fps"
ROLL_RAD = "attitude/phi-rad"
PITCH_RAD = "attitude/theta-rad"
YAW_RAD = "attitude/psi-rad"
P_RAD_S = "velocities/p-rad_sec"
Q_RAD_S = "velocities/q-rad_sec"
R_RAD_S = "velocities/r-rad_sec"
WEIGHT_ON_WHEELS = "gear/wow"

# The F450's ESC inputs, in engine order (front right, aft left, front left, aft right). Its
# FCS passes each one, clipped to [0, 1], to that engine's throttle position: with the FCS
# switched off (FCS_ENABLED = 0) the vehicle writes THROTTLE_POS_NORM directly, which is the
# same command without the FCS's cost (about half of a JSBSim step: its channels and the
# model's unused IMU, barometer and GPS systems).
ESC_COMMANDS = (
    "fcs/cmdFR_ext_nd",
    "fcs/cmdAL_ext_nd",
    "fcs/cmdFL_ext_nd",
    "fcs/cmdAR_ext_nd",
)
THROTTLE_POS_NORM = tuple(f"fcs/throttle-pos-norm[{index}]" for index in range(4))
FCS_ENABLED = "simulation/models/FGFCS/enabled"

# Rotor thrusts, in the same engine order (read for the energy model).
ENGINE_THRUST_LBS = tuple(f"propulsion/engine[{index}]/thrust-lbs" for index in range(4))

AIRCRAFT_F450 = "F450"
