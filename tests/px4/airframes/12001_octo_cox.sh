#!/bin/sh
#
# rotorgen fixture: PX4's init.d/airframes/12001_octo_cox before 1.13 (Generic 10" Octo
# coaxial geometry), a legacy-mixer airframe: `set MIXER octo_cox` names a mixer file.
# expect: refused: 14:1: legacy mixer airframe: `set MIXER octo_cox`
#
# @name Generic 10" Octo coaxial geometry
# @type Octorotor Coaxial
# @class Copter
#

. ${R}etc/init.d/rc.mc_octo_defaults

set MIXER octo_cox
