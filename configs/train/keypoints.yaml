# Training configuration of the shipped keypoint model (scripts/train_keypoints.sh).
# Keys: include/conesight/train/keypoint_training.h (KeypointTrainOptions).
network:
  preset: compact        # 64x64 input, ~30 MFLOP per crop
learning_rate: 0.002     # Adam, peak; warm-up then cosine
warmup_steps: 100
epochs: 120            # 40 gave synthetic validation 0.0133, 120: 0.0119 (about 21 min here)
batch_size: 32
seed: 1
threads: 1             # 1: fast and immune to a busy second core (OpenMP spin-waits)
checkpoint_every: 200
loss:
  horz: 0.055            # the paper's geometric gains
  vert: 0.038
augment:
  crop_shrink: 0.14      # down to a box without margin: hand-cut real crops are that tight
  crop_grow: 0.12
  flip_probability: 0.5
  hue_shift_deg: 4
  saturation: 0.35
  value: 0.4
  blur_probability: 0.3
  noise_probability: 0.3
  jpeg_probability: 0.3
