#!/bin/bash
# ovm.sh (overtaking_v0 from its charts alone: two-scale monotone robustness shaping, SAC, road position) with a
# moving Other in training: each world spawns Other at U[0, SPREAD] m/s (default 6), which its lane keeper keeps.
# Other at 8 and 10 m/s is never seen in training; measure it with tscbench eval --param other_speed=V (the
# trainer's own --transfer other_speed=V keeps the spread, i.e. U[V, V + SPREAD]). $1 seed, $2 out.
EXTRA="--param other_speed_spread=${SPREAD:-6} ${EXTRA}" exec bash experiments/recipes/ovm.sh "$1" "$2"
