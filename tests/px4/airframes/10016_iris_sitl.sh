#!/bin/sh
#
# rotorgen fixture: PX4's ROMFS/px4fmu_common/init.d-posix/airframes/10016_iris (3DR Iris
# Quadrotor SITL, PX4 1.13 and later): the rotors as CA_ parameters after an include.
# expect: imports: 4 rotors; positions [0.1515, 0.245], [-0.1515, -0.1875], [0.1515, -0.245], [-0.1515, 0.1875]; spins ccw, ccw, cw, cw
#
# @name 3DR Iris Quadrotor SITL
# @type Quadrotor Wide
#

. ${R}etc/init.d/rc.mc_defaults


param set-default CA_AIRFRAME 0

param set-default CA_ROTOR_COUNT 4
param set-default CA_ROTOR0_PX 0.1515
param set-default CA_ROTOR0_PY 0.245
param set-default CA_ROTOR0_KM 0.05
param set-default CA_ROTOR1_PX -0.1515
param set-default CA_ROTOR1_PY -0.1875
param set-default CA_ROTOR1_KM 0.05
param set-default CA_ROTOR2_PX 0.1515
param set-default CA_ROTOR2_PY -0.245
param set-default CA_ROTOR2_KM -0.05
param set-default CA_ROTOR3_PX -0.1515
param set-default CA_ROTOR3_PY 0.1875
param set-default CA_ROTOR3_KM -0.05

param set-default PWM_MAIN_FUNC1 101
param set-default PWM_MAIN_FUNC2 102
param set-default PWM_MAIN_FUNC3 103
param set-default PWM_MAIN_FUNC4 104
