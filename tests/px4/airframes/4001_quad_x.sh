#!/bin/sh
#
# rotorgen fixture: PX4's ROMFS/px4fmu_common/init.d/airframes/4001_quad_x as of PX4 1.14
# (Generic Quadcopter), a generic frame whose start-up script only includes a defaults
# script: the geometry is not in the file.
# expect: refused: 26:1: CA_ROTOR_COUNT is missing: this airframe takes everything from
#
# @name Generic Quadcopter
#
# @type Quadrotor x
# @class Copter
#
# @output MAIN1 motor 1
# @output MAIN2 motor 2
# @output MAIN3 motor 3
# @output MAIN4 motor 4
# @output MAIN5 feed-through of RC AUX1 channel
# @output MAIN6 feed-through of RC AUX2 channel
#
# @output AUX1 feed-through of RC AUX1 channel
# @output AUX2 feed-through of RC AUX2 channel
# @output AUX3 feed-through of RC AUX3 channel
# @output AUX4 feed-through of RC FLAPS channel
#

. ${R}etc/init.d/rc.mc_quad_defaults
