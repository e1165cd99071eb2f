# Third stage of the shipped detector's recipe (scripts/train_detector.sh): stage 2's wider
# horizontal stretch, plus distractors drawn away from the cones on a quarter of the images (overlay
# curves and text, buttons, signs, blobs in the cones' colours among others; train::
# add_distractors), because real onboard frames carry such things and the simulator's scenes
# do not. The learning rate comes from the command line. No mosaics here: stage 2 trains on them,
# and the last epochs see whole images, as the car does (docs/detector.md "Mosaics in stage 2,
# whole images in stage 3"). Half of the images get another camera's white balance and tone
# curve, a fifth a sideways motion blur (train::add_camera_response, add_motion_blur): the
# simulator renders with one camera and a 2 ms exposure, whose own blur is slight (docs/detector.md
# "Another camera's colours and a motion blur in stage 3").
warmup_steps: 50
augment:
  aspect: 0.45
  distractor_probability: 0.25
  camera_response_probability: 0.5
  motion_blur_probability: 0.2
# Not the paper's loss alone: a sixth term, 1 - CIoU of each positive's box, which fits the
# boxes better at the IoU the evaluation counts (docs/detector.md "A box-overlap term").
loss:
  iou: 1.5
