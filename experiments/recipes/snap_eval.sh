#!/bin/bash
# stress (no shield), the training mix's phantom stops, the standing-car grid and 200 test episodes on the training spawn of a checkpoint folder $1 (a/ c/), results next to it
D=$1
.venv/bin/tscbench stress zipper_v1 --agents $D --no-shield --episodes 10 --seed 1000 --out $D/stress --quiet > $D/stress.txt 2>&1
.venv/bin/python experiments/training_mix_phantoms.py $D --episodes 100 > $D/mix.txt 2>&1
.venv/bin/python experiments/standing_car.py $D > $D/standing.txt 2>&1
