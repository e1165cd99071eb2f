# conesight pipeline configuration (docs/pipeline.md)
threads: 2
opencv_threads: 1
time:
  window: 400
  min_samples: 8
  max_restamp_ms: 15
  step_detect_ms: 50
  stereo_history: 64
preprocess:
  mono_binning: 2
  crop_above_horizon: true
  horizon_margin_deg: 2
  crop_row_multiple: 32
detect:
  model: models/detector/compact.pt
  batch: true
  score_threshold: 0.5
  nms_iou_threshold: 0.3
  class_agnostic_nms: true
  box_fusion_iou: 0.4
  # Soft NMS: a box overlapping a kept one by nms_iou_threshold..soft_nms_max_iou stays with its
  # score times exp(-IoU^2 / sigma), below score_threshold at 0.1 (0 = hard NMS).
  soft_nms_sigma: 0.1
  soft_nms_max_iou: 0.7
  max_detections: 100
  # A second, half-size pass for cones larger than training's (0 = never), on images at least
  # near_pass_min_image_height_px tall only: the binned 800x320 frames never get it
  # (docs/detector.md, "A near pass").
  near_pass_scale: 0.5
  near_pass_min_height_px: 48
  near_pass_min_image_height_px: 480
  # Ignore masks: PNGs, white where no cone can be (the car's own nose, wheels or mirrors in
  # view), black elsewhere; the mono one in the raw mono image's pixels, the stereo one in the
  # rectified left image's (any resolution of the same shape). Boxes a mask covers by
  # ignore_mask_max_covered or more go before the 3D stages. "" = none.
  mono_ignore_mask: ""
  stereo_ignore_mask: ""
  ignore_mask_max_covered: 0.5
mono:
  enabled: true
  keypoint_model: models/keypoints/keypoints.pt
  keypoint_margin: 0.2
  keypoint_threads: 1
  keypoint_turn_wide_crops: true
  keypoint_turn_step_deg: 30
  keypoint_turn_min_gain: 0.15
  max_range_m: 8
  outside_stereo_max_range_m: 22
  stereo_view_margin_px: 10
  min_box_height_px: 10
  max_reprojection_px: 6
  reject_implausible: false
  pnp:
    solver: ippe
    assume_upright: true
    refine: true
    retry_threshold_px: 2
    keypoint_sigma_px: 1
    max_tilt_deg: 25
    ground_tolerance_m: 0.15
    max_range_m: 100
  ground_fit: true
  ground:
    prior_sigma_deg: 1.5
    max_tilt_deg: 5
    min_cones: 2
    huber_px: 2
    cone_misfit_px: 4
    max_fit_range_m: 25
    tilt_walk_deg_per_sqrt_s: 1.5
    tilt_rate_walk_deg_per_s_per_sqrt_s: 0
    tilt_rate_sigma_deg_per_s: 5
    prior_gate_chi2: 9.21
  stereo_ground: true
  stereo_cone_ground: true
stereo:
  enabled: true
  max_range_m: 30
  min_box_height_px: 5
  disparity:
    mode: sgbm_3way
    block_size: 9
    min_disparity: 0
    num_disparities: 64
    uniqueness_ratio: 5
    speckle_window: 100
    speckle_range: 2
    disp12_max_diff: 1
    pre_filter_cap: 31
  cluster:
    min_saturation: 0.3
    min_value: 0.3
    exposure_percentile: 0.99  # min_value relative to the frame's exposure; 0: fixed
    max_points: 200
    clusters: 3
    colour_scale_m: 0.5
    kmeans_iterations: 10
    min_points: 5
    correct_surface_bias: true
    disparity_sigma_px: 0.2
    merge_hue_deg: 25
    hue_tolerance_deg: 35
    hue_sigma_deg: 15
    box_centre_sigma: 0.2
    refine_disparity: true
    fit_disparity_gate_px: 0.3
  ground:
    min_range_m: 4
    max_range_m: 20
    stride_px: 2
    disparity_sigma_px: 0.3
    gate_sigma: 3
    max_tilt_deg: 5
    refine_photometric: true
    photometric_blur_px: 1
    max_refine_step_deg: 2
    min_texture_ratio: 12
    refined_pitch_floor_deg: 0.05
    refined_roll_floor_deg: 0.2
  cone_ground:
    min_range_m: 3
    max_range_m: 25
    min_cones: 3
    height_sigma_m: 0.01
    height_sigma_per_m: 0.001
    offset_sigma_m: 0.05
    gate_sigma: 3
    max_tilt_deg: 5
    pitch_floor_deg: 0.02
    roll_floor_deg: 0.05
merge:
  gate_m: 0.8
  min_sigma_m: 0.03
output:
  csv: false
  fsync: false
  annotate_every: 0
