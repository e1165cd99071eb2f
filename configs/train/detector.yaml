# Training configuration of the cone detector: `conesight train detector --config FILE`.
# Every key is optional; these are the defaults (flags on the command line win).
network:
  preset: compact          # compact (CPU, 1.28 GFLOP at 800x320) | yolov3 (Darknet-53, GPU) | tiny
  # Override the preset's shape if you like:
  # stem_channels: 16
  # stem_stride: 2
  # stages: [[24, 1], [48, 2], [96, 2], [192, 1]]   # [channels, residual blocks], stride 2 each
  # neck_convs: 1
  # num_heads: 3           # the last num_heads stages get a head: 4 adds one at stride 4
  # anchors_per_head: 3    # (with anchors_from_data, k-means makes num_heads * this anchors)
  # input_width: 800
  # input_height: 320
  # xy_scale: 1            # a cell's centre range: 1 (0, 1) as YOLOv3, 2 (-0.5, 1.5) as YOLOv5
anchors_from_data: true    # k-means (9 anchors) on the training boxes
anchor_min_height_px: 8    # ... at least this tall (far cones of 2-7 px would pull them down)
optimizer: adam            # adam (paper) | sgd (momentum 0.9, Nesterov: the paper's comparison)
learning_rate: 0.001       # peak; linear warm-up, then cosine down to 5 %
weight_decay: 0
warmup_steps: 100
epochs: 30
batch_size: 8
checkpoint_every: 200      # steps
log_every: 20              # steps
seed: 1
threads: 2
val_min_height_px: 0
ema_decay: 0               # moving average of the weights (e.g. 0.999); model.pt is it. 0: off
loss:                      # the paper's five-term loss: gains of each term
  cls: 1.0                 # conesight's choice (the paper does not give it)
  bg: 25.41
  fg: 0.09
  xy: 1.92
  wh: 1.33
  iou: 0                   # not the paper's: a sixth term, 1 - CIoU of each positive's box (0: off)
  ignore_iou: 0.5          # predicted boxes overlapping a cone this much are not background
  extra_anchor_iou: 0.2    # besides its best anchor a cone trains every anchor fitting it this well
  neighbour_cells: false   # not the paper's: also the 2 cells nearest its centre (sets xy_scale 2)
  iou_objectness: false    # not the paper's: a positive's objectness target is its box's IoU, not 1
augment:
  enabled: true
  scale_min: 0.6
  scale_max: 1.7
  aspect: 0.25             # horizontal stretch 1 +- aspect
  flip_probability: 0.5
  hue_shift_deg: 4         # small: blue must stay blue, yellow yellow
  saturation: 0.35
  value: 0.4
  blur_probability: 0.2
  noise_probability: 0.3
  jpeg_probability: 0.3
  occlusion_probability: 0.3
  distractor_probability: 0  # draw non-cone things (overlays, buttons, signs) away from the cones
  max_distractors: 6         # ... 1 to this many per image (the recipe's stage 3: 0.25)
  haze_probability: 0        # blend toward a bright airlight, most at the top row (far cones)
  haze_strength: 0.45        # ... with at most this weight
  mosaic_probability: 0      # 2x2 mosaic of four training images' random crops (YOLOv4's)
  camera_response_probability: 0  # another camera: white balance and tone curve (gamma)
  white_balance: 0.05        # ... each channel's gain in 1 +- this
  max_gamma: 1.4             # ... gamma log-uniform in [1 / this, this]
  motion_blur_probability: 0 # a sideways smear (within 20 degrees of horizontal)
  max_motion_blur_px: 7      # ... 3 to this many pixels long (odd lengths)
