#!/bin/bash
# ovm.sh (overtaking_v0 from its charts alone: two-scale monotone robustness shaping, SAC, road position) with
# Other parked farther away in training (x_other = X, default 150 m: Ego starts 130-150 m behind it), so that the
# policy also learns the gaps above 100 m that a moving Other opens; Other never moves in training. Test on the
# default worlds with tscbench eval (--param other_speed=V for the transfer). $1 seed, $2 out.
EXTRA="--param x_other=${X:-150} ${EXTRA}" exec bash experiments/recipes/ovm.sh "$1" "$2"
