# One-value space: the trials train the tuned config unchanged (seed check of the study).
algo: ppo
params:
  clip_range: {categorical: [0.1]}
