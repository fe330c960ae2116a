#!/bin/sh
#
# rotorgen fixture: PX4's init.d/airframes/4011_dji_f450 (DJI Flame Wheel F450, a 450 mm quad
# X: hubs 0.159 m along each body axis) in the PX4 1.8 layout, where the parameters sat in an
# `if [ $AUTOCNF = yes ]` block, here with the rotors written as CA_ parameters inside it.
# rotorgen cannot evaluate the condition, so it refuses rather than half-apply the block.
# expect: refused: 16:1: CA_ROTOR_COUNT is set inside the conditional block `if [ $AUTOCNF = yes ]`
#
# @name DJI Flame Wheel F450
# @type Quadrotor x
# @class Copter
#
sh /etc/init.d/rc.mc_defaults
if [ $AUTOCNF = yes ]
then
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
	param set MC_ROLL_P 7.0
fi
set MIXER quad_x
