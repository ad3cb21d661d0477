#!/bin/bash
# overtaking_oncoming_v0 from its charts alone (issue 21 item 5, stop 40): SAC, road-position action, ovm.sh's two
# footprint-chart terms, the rule paid once when it breaks (!-3) and its consequence (overtaking_oncoming_clear) as a
# cost per sample, at the discount 0.995 per decision (waiting for the oncoming car is taxed less); an entropy floor.
# LW / PW set: Ego near a lane centre (overtaking_lane_ego) and keeping pace (overtaking_pace_ego) as costs too.
# $1 seed, $2 out; STEPS (default 300000), CW (the cost's weight, default 1), EXTRA (more train options), SPEC (replaces
# the reward spec), TRANSFER (replaces the --transfer evaluations; with a speed spread give e.g.
# 'other_speed=10 oncoming_speed_spread=0').
SPEC=${SPEC-'ego=overtaking_lanes*10@0.5,1$10:delta; ego=overtaking_lanes*10@0.5,20:delta; ego=overtaking_oncoming_rule*10:delta!-3; ego=overtaking_oncoming_clear*'"${CW:-1}"':cost'"${LW:+; ego=overtaking_lane_ego*$LW:cost}${PW:+; ego=overtaking_pace_ego*$PW:cost}"}
exec .venv/bin/tscbench train overtaking_oncoming_v0 --steps ${STEPS:-300000} --eval-every 25000 --seed $1 --reward progress \
  --lateral road --gamma ${GAMMA:-0.995} --reward-spec "$SPEC" --success-chart overtaking_lanes --alpha-min 0.05 \
  $(for t in ${TRANSFER:-other_speed=10 oncoming_speed=10 oncoming_speed=25}; do echo --transfer $t; done) --out $2 ${EXTRA}
