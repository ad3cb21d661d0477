#!/bin/bash
# zipper B from its charts alone (issue 21, stop 40): SAC, road-position action (B changes lanes). The reward: B's part
# of the script (zipper_b, paid as its progress change with a robustness bonus across the road (BON, default @0.5,1),
# a hold bonus and an acceptance bonus), the whole script (zipper_script, its change), and as costs per sample the
# safe-distance and standstill-gap charts with b as the follower (zipper_safe_b, zipper_gap_b; weight SF, default 1)
# keeping near a lane centre (zipper_lane_b; weight LW, default 0.5) and (PW set) keeping pace on a free
# way (zipper_pace_b; weight PW); the safety terms at CP (default 30), discount
# 0.995 per decision, actor learning rate 1e-4, an entropy floor. A and C are the scripted reactive drivers (DRA, DRC;
# the environment B learns in). $1 seed, $2 out; STEPS (default 600000), EXTRA (more train options), SPEC (replaces
# the reward spec).
SPEC=${SPEC-'b=zipper_b*10'"${BON-@0.5,1}"'~0.5,1$1:delta!0; b=zipper_script*10:delta!0; b=zipper_safe_b*'"${SF:-1}"':cost; b=zipper_gap_b*'"${SF:-1}"':cost; b=zipper_lane_b*'"${LW:-0.5}"':cost'"${PW:+; b=zipper_pace_b*$PW:cost}"}
exec .venv/bin/tscbench train zipper_v1 --role b --driver a=${DRA:-compliant} --driver c=${DRC:-compliant} \
  --steps ${STEPS:-600000} --eval-every 40000 --lateral road --gamma 0.995 --reward progress --reward-spec "$SPEC" \
  --success-chart zipper_script --param collision_penalty=${CP:-30} --param offroad_penalty=${CP:-30} \
  --param blocked_penalty=${CP:-30} --param terminate_on_blocked=false --param spawn_spread=0.5 --actor-lr 1e-4 \
  --alpha-min 0.05 --seed $1 --out $2 ${EXTRA}
