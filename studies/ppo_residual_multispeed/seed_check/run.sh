#!/bin/sh
# Seed check of the ppo_residual_multispeed study: the base config and the tuned config (trial 5), each trained
# for the study's 1e5 steps and scored on the study's 20 validation episodes. Each run adds two trials per config
# (seeds 100, 101; run again: 102, 103, joining the journals); run from the repository root with towfish on PATH.
set -e
d=studies/ppo_residual_multispeed/seed_check
for which in base tuned; do
    if [ "$which" = base ]; then cfg=configs/ppo_residual_multispeed.yaml; else cfg=configs/ppo_residual_multispeed_tuned.yaml; fi
    nice -n 10 towfish tune "$cfg" --search-space "$d/space_$which.yaml" --n-trials 2 --n-timesteps 100000 \
        --n-evaluations 5 --max-trial-seconds 300 --pruner none --sampler random --seed 100 \
        --study-name "seed_check_$which" --study-dir "$d/$which" --tuned-config "$d/$which/tuned.yaml"
done
