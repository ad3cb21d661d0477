#!/bin/bash
# overtaking_v0 from its charts alone with a curriculum over Other's speed (issue 21 item 5, stop 41): ovm.sh's reward
# spec and options, and training worlds whose Other is parked for the first 60,000 sim steps, then drives at a speed
# drawn per world from U[0, s], s growing linearly to 10 m/s at 160,000 sim steps and kept there
# (--curriculum other_speed_spread=0@60000-160000 --param other_speed_spread=10). The trainer's validation and test are
# on U[0, 10]; its --transfer lines keep the spread (U[V, V + 10]); `tscbench eval --param other_speed=V` gives a
# fixed speed. $1 seed, $2 out; STEPS, EXTRA, SPEC as in ovm.sh.
EXTRA="--curriculum other_speed_spread=0@60000-160000 --param other_speed_spread=10 ${EXTRA}" \
  exec bash "$(dirname "$0")/ovm.sh" "$@"
