#!/bin/sh
#
# rotorgen fixture: the DJI Flame Wheel F450 (4011_dji_f450) again, with only its gains in the
# PX4 1.8-style `if [ $AUTOCNF = yes ]` block and the rotors as CA_ parameters outside it: the
# block holds no geometry, so it does not matter whether PX4 applies it, and the legacy
# `set MIXER quad_x` is ignored with a note because the CA_ parameters give the geometry.
# expect: imports: 4 rotors; positions [0.159, 0.159], [-0.159, -0.159], [0.159, -0.159], [-0.159, 0.159]; spins ccw, ccw, cw, cw
#
# @name DJI Flame Wheel F450
# @type Quadrotor x
# @class Copter
#
sh /etc/init.d/rc.mc_defaults
if [ $AUTOCNF = yes ]
then
	param set MC_ROLL_P 7.0
	param set MC_ROLLRATE_P 0.15
fi
param set CA_ROTOR_COUNT 4
param set CA_ROTOR0_PX 0.159
param set CA_ROTOR0_PY 0.159
param set CA_ROTOR1_PX -0.159
param set CA_ROTOR1_PY -0.159
param set CA_ROTOR2_PX 0.159
param set CA_ROTOR2_PY -0.159
param set CA_ROTOR2_KM -0.05
param set CA_ROTOR3_PX -0.159
param set CA_ROTOR3_PY 0.159
param set CA_ROTOR3_KM -0.05
set MIXER quad_x
