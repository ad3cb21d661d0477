#!/bin/bash
# beside snap_eval.sh: 100 test episodes on the bench's spawn (test.json), B stopping early for good (early.txt), the standing-car grid with A standing (standing_a.txt) for a checkpoint folder $1 (a/ c/)
D=$1
.venv/bin/tscbench eval zipper_v1 --agents $D --episodes 100 --param spawn_blocking=0 --quiet > $D/test.json 2>&1
.venv/bin/python experiments/training_mix_phantoms.py $D --program early --stop-prob 1 --param episode_time=40 > $D/early.txt 2>&1
.venv/bin/python experiments/standing_car.py $D --leader a > $D/standing_a.txt 2>&1
