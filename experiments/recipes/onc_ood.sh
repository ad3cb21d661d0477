#!/bin/bash
# The oncoming ego on the default worlds and out of distribution (issue 21 item 5): one `tscbench eval` per row,
# $2 episodes each (default 200), on the held-out test seeds; success completes Fig. 1, the footprint chart and the
# oncoming rule, with no collision and nobody off the road. $1 a checkpoint folder holding ego/.
# Rows: the default worlds; oncoming traffic in every world; Other driving at 5 and 10 m/s; the oncoming car at 10,
# 20 and 25 m/s; Other at 10 m/s with the oncoming car at 10 and at 25 m/s; Other parked 150 m away.
N=${2:-200}
for p in "" "no_oncoming=0" "other_speed=5" "other_speed=10" "oncoming_speed=10" "oncoming_speed=20" \
         "oncoming_speed=25" "other_speed=10 oncoming_speed=10" "other_speed=10 oncoming_speed=25" "x_other=150"; do
  args=""; for kv in $p; do args="$args --param $kv"; done
  .venv/bin/tscbench eval overtaking_oncoming_v0 --agents "$1" --success-chart overtaking_lanes --episodes "$N" $args \
    | tail -n 1 | python3 -c "import json, sys; d = json.load(sys.stdin); print(f\"{'${p:-default}':34s} success {d['success_rate']:.3f}  rule violated {d['overtaking_oncoming_rule/final_violated']:3d}  Fig. 1 violated {d['overtaking/final_violated']:3d}  footprint chart violated {d['overtaking_lanes/final_violated']:3d}  end {d['mean_end_time_s']:.1f} s  collisions {d['collision_rate']:.3f}  off road {d['offroad_rate']:.3f}\")"
done
