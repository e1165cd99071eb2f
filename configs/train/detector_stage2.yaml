# Second stage of the shipped detector's recipe (scripts/train_detector.sh): continues from
# the first stage's weights with a fresh warm-up and cosine schedule at half the learning
# rate, and a wider horizontal stretch (real datasets come squeezed to 1:1 from 16:9, which
# narrows cones to 0.56 of their width).
learning_rate: 0.0005
warmup_steps: 50
augment:
  aspect: 0.45
