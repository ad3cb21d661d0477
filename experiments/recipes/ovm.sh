#!/bin/bash
# overtaking_v0 from its charts alone (issue 21 item 5): SAC, road-position action, the footprint chart paid as its
# progress change in two terms whose robustness bonuses (weight 0.5 each) look at two margin scales, 1 m (across the
# road: into the left lane and back) and 20 m (along it: past Other, 50 m ahead), so that the potential never falls
# at a node (sum of bonus weights x 2 <= sum of term weights), and the acceptance bonus $10; an entropy floor.
# $1 seed, $2 out; STEPS (default 200000), EXTRA (more train options), SPEC (replaces the reward spec).
SPEC=${SPEC-'ego=overtaking_lanes*10@0.5,1$10:delta; ego=overtaking_lanes*10@0.5,20:delta'}
exec .venv/bin/tscbench train overtaking_v0 --steps ${STEPS:-200000} --eval-every 25000 --seed $1 --reward progress \
  --lateral road --reward-spec "$SPEC" --success-chart overtaking_lanes --alpha-min 0.05 \
  --transfer other_speed=8 --transfer other_speed=10 --out $2 ${EXTRA}
