#!/bin/sh
#
# rotorgen fixture: PX4's init.d/airframes/10016_3dr_iris before 1.13 (3DR Iris Quadrotor):
# rate-loop gains as parameters, the geometry as the legacy mixer quad_w.
# expect: refused: 14:1: legacy mixer airframe: `set MIXER quad_w`
#
# @name 3DR Iris Quadrotor
# @type Quadrotor Wide
# @class Copter
#

. ${R}etc/init.d/rc.mc_quad_defaults

set MIXER quad_w

param set-default MC_ROLL_P 7
param set-default MC_ROLLRATE_P 0.15
param set-default MC_ROLLRATE_I 0.05
param set-default MC_ROLLRATE_D 0.004
param set-default MC_PITCH_P 7
param set-default MC_PITCHRATE_P 0.15
param set-default MC_PITCHRATE_I 0.05
param set-default MC_PITCHRATE_D 0.004
param set-default MC_YAW_P 2.5
param set-default MC_YAWRATE_P 0.25
param set-default MC_YAWRATE_I 0.25
param set-default MC_YAWRATE_D 0
