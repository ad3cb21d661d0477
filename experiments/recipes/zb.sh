#!/bin/bash
# zipper B from its charts alone (issue 21, stop 40): SAC, road-position action (B changes lanes), B's part of the
# script (zipper_b, paid as its progress change with a hold bonus, a robustness bonus across the road (BON, default
# @0.5,1) and an acceptance bonus) and the whole script (zipper_script, its change), the safety terms at CP (default 300), discount
# 0.995 per decision; A and C are the scripted reactive drivers (the environment B learns in); an entropy floor.
# $1 seed, $2 out; STEPS (default 400000), EXTRA (more train options), SPEC (replaces the reward spec).
SPEC=${SPEC-'b=zipper_b*10'"${BON-@0.5,1}"'~0.5,1$1:delta!0; b=zipper_script*10:delta!0'}
exec .venv/bin/tscbench train zipper_v1 --role b --driver a=${DRA:-compliant} --driver c=${DRC:-compliant} \
  --steps ${STEPS:-400000} --eval-every 40000 --lateral road --gamma 0.995 --reward progress --reward-spec "$SPEC" \
  --success-chart zipper_script --param collision_penalty=${CP:-300} --param offroad_penalty=${CP:-300} --param blocked_penalty=${CP:-300} \
  --param terminate_on_blocked=false --param spawn_spread=0.5 --alpha-min 0.05 --seed $1 --out $2 ${EXTRA}
