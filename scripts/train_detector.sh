#!/usr/bin/env bash
# The detector recipe of models/detector/MODEL_CARD.md, from a clean checkout:
# simulate training and validation recordings, export YOLO datasets of the mono and the
# stereo-left camera, prepare them to the detector input (800x320), then train.
# Every stage skips what is already there, so an interrupted run continues where it stopped
# (training resumes from its last checkpoint).
# Usage: scripts/train_detector.sh [WORK_DIR] [stage...]
#   stages: data train eval finetune crossval (default: data train eval; finetune is the
#   fine-tuning on the public real set, run after them; crossval the same with another run
#   held out, for the figures only)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
work="${1:-$root/work/detector}"
shift || true
stages="${*:-data train eval}"
# CONESIGHT: another conesight binary (default: this checkout's build).
cs="${CONESIGHT:-$root/build/apps/conesight/conesight}"
tracks_dir="$root/../shared/data/tracks"
mkdir -p "$work"

# Training seeds 100..139 (and 140..147, stage 3), validation seeds 9000..9003 and test
# seeds 9100..9107 never overlap.
track_of() {
  case $(( $1 % 8 )) in
    4) echo acceleration ;;
    5) echo skidpad ;;
    6) if [[ -f "$tracks_dir/eufs_big_track.csv" ]]; then echo "$tracks_dir/eufs_big_track.csv"; else echo autocross; fi ;;
    7) if [[ -f "$tracks_dir/fsds_droneport.csv" ]]; then echo "$tracks_dir/fsds_droneport.csv"; else echo autocross; fi ;;
    *) echo autocross ;;
  esac
}

# The large orange cones stand mostly on the acceleration and skidpad tracks, 10 of the 40
# training recordings: stage 3 sees 8 more of those two (seeds 140..147).
large_orange_track_of() {
  if (( $1 % 2 == 0 )); then echo acceleration; else echo skidpad; fi
}

make_split() {  # split first_seed last_seed frames [track_function [simulate-args...]]
  local split=$1 first=$2 last=$3 frames=$4 track_fn=${5:-track_of}
  shift $(( $# < 5 ? $# : 5 ))
  local extra=("$@")
  for seed in $(seq "$first" "$last"); do
    local rec="$work/recordings/$split-$seed"
    if [[ ! -f "$work/prepared/$split-stereo-$seed/data.yaml" ]]; then
      echo "== $split seed $seed: $("$track_fn" "$seed")"
      "$cs" simulate --track "$("$track_fn" "$seed")" --seed "$seed" --frames "$frames" \
        --no-depth --out "$rec" --force -q ${extra[@]+"${extra[@]}"}
      "$cs" dataset export --recording "$rec" --format yolo --out "$work/exported/$split-mono-$seed" --force
      "$cs" dataset export --recording "$rec" --format yolo --camera stereo_left \
        --out "$work/exported/$split-stereo-$seed" --force
      # The mono camera delivers 1600x640; the detector sees it 2x2 binned.
      "$cs" dataset prepare --data "$work/exported/$split-mono-$seed" --scale 0.5 \
        --out "$work/prepared/$split-mono-$seed" --force
      "$cs" dataset prepare --data "$work/exported/$split-stereo-$seed" --scale 1 \
        --out "$work/prepared/$split-stereo-$seed" --force
      rm -rf "$rec" "$work/exported/$split-mono-$seed" "$work/exported/$split-stereo-$seed"
    fi
  done
}

if [[ " $stages " == *" data "* ]]; then
  # Half of the training cones come from other makers (slimmer, a smaller plate, another
  # shade, some dark-topped; docs/sim-world.md), as real cones do: trained on them the
  # synthetic-only model finds more of the real set's cones (docs/detector.md, "Other makers'
  # cones in the recipe"). Validation and test recordings keep the rules' cone.
  make_split train 100 139 40 track_of --cone-variety-probability 0.5
  make_split val 9000 9003 30
  # Half of their orange cones are common traffic cones (the small ones one broad white
  # band, the large ones two): the real set's orange cones are, and the rules' two thin
  # bands alone left the synthetic-only model blind to them.
  make_split orange 140 147 40 large_orange_track_of --traffic-cone-probability 0.5 \
    --cone-variety-probability 0.5
fi

train_run() {  # out_dir train-detector-args...: skip if its model is there, else (re)start it
  local out=$1; shift
  local resume=()
  if [[ -f "$out/checkpoint/state.json" ]]; then resume=(--resume); fi
  if [[ ! -f "$out/model.pt" ]]; then
    "$cs" train detector "$@" --out "$out" "${resume[@]}"
  fi
}

if [[ " $stages " == *" train "* ]]; then
  args=()
  for d in "$work"/prepared/train-*; do args+=(--data "$d"); done
  for d in "$work"/prepared/val-*; do args+=(--val "$d"); done
  train_run "$work/train" "${args[@]}" --network compact --epochs 12 --batch 8 \
    --learning-rate 1e-3 --seed 1 --threads 2
  # Stage 2: 12 more epochs from stage 1, half of the images 2x2 mosaics
  # (configs/train/detector_stage2.yaml).
  train_run "$work/train2" "${args[@]}" --init "$work/train/model.pt" \
    --config "$root/configs/train/detector_stage2.yaml" --epochs 12 --batch 8 --seed 3 --threads 2
  # Stage 3: 4 epochs more from stage 2 at 2e-4 on whole images, with distractors on a quarter
  # of them, another camera's colours on half and a motion blur on a fifth, and the CIoU box term
  # (configs/train/detector_stage3.yaml; docs/detector.md "A third stage", "A box-overlap term",
  # "Another camera's colours"), and the 8 extra acceleration and skidpad recordings added
  # (docs/detector.md "The 8 sets in stage 3").
  for d in "$work"/prepared/orange-*; do
    if [[ ! -d "$d" ]]; then
      echo "train_detector: no $work/prepared/orange-* sets; run the data stage first" >&2
      exit 1
    fi
    args+=(--data "$d")
  done
  train_run "$work/train3" "${args[@]}" --init "$work/train2/model.pt" \
    --config "$root/configs/train/detector_stage3.yaml" --learning-rate 2e-4 --epochs 4 \
    --batch 8 --seed 5 --threads 2
  mkdir -p "$root/models/detector"
  cp "$work/train3/model.pt" "$root/models/detector/compact.pt"
  cp "$work/train/log.csv" "$root/models/detector/compact_train_log_stage1.csv"
  cp "$work/train2/log.csv" "$root/models/detector/compact_train_log_stage2.csv"
  cp "$work/train3/log.csv" "$root/models/detector/compact_train_log_stage3.csv"
fi

if [[ " $stages " == *" eval "* ]]; then
  # Held-out test seeds (never used for training or validation): 9100..9107 cover every
  # track kind of track_of (acceleration, skidpad, the two track maps, four autocross).
  make_split test 9100 9107 30
  targs=()
  for seed in $(seq 9100 9107); do
    targs+=(--data "$work/prepared/test-mono-$seed" --data "$work/prepared/test-stereo-$seed")
  done
  model="${MODEL:-$root/models/detector/compact.pt}"
  "$cs" eval detector --model "$model" "${targs[@]}" --min-height 10 \
    --json "$work/eval_synthetic.json" --plots "$work/plots_synthetic"
  # With the near pass forced on these 320-row frames, which by default do not get it
  # (DetectorOptions::near_pass_min_image_height_px): what it would do for the car.
  "$cs" eval detector --model "$model" "${targs[@]}" --min-height 10 \
    --near-pass-min-image-height 0 --json "$work/eval_synthetic_near_pass.json"
  # And each test recording alone (mono + stereo-left), so that a hard track kind shows.
  for seed in $(seq 9100 9107); do
    "$cs" eval detector --model "$model" --data "$work/prepared/test-mono-$seed" \
      --data "$work/prepared/test-stereo-$seed" --min-height 10 \
      --json "$work/eval_synthetic_$seed.json" 2>&1 | grep "mAP" | sed "s|^|  $seed $(basename "$(track_of "$seed")" .csv):|"
  done
  if [[ -d "$root/../shared/data/real/bgracing" ]]; then
    # bgracing stores 16:9 frames squeezed to 640x640: the detector sees them stretched
    # back (--input-scale), its boxes are scored against the labels as stored. At 640 rows
    # they get the detector's near pass for cones larger than training's (docs/detector.md).
    "$cs" eval detector --model "$model" --data "$root/../shared/data/real/bgracing" \
      --min-height 8 --input-scale 1.78 1 --json "$work/eval_bgracing.json" \
      --plots "$work/plots_bgracing"
    # And without it, to show what it gains.
    "$cs" eval detector --model "$model" --data "$root/../shared/data/real/bgracing" \
      --min-height 8 --input-scale 1.78 1 --near-pass 0 \
      --json "$work/eval_bgracing_without_near_pass.json"
  else
    echo "train_detector: no real set at $root/../shared/data/real/bgracing; its eval skipped" >&2
  fi
fi

# Fine-tuning on the real bgracing set (whole runs held out, so that no held-out frame has a
# near-twin in training). bgracing stores 16:9 frames squeezed to 640x640: training sees them
# stretched back (`dataset prepare --stretch-x 1.78`, cut into 800x320 tiles), evaluation
# shows the detector each frame stretched back (`eval detector --input-scale 1.78 1`) and
# scores its boxes against the labels as stored.
real="$root/../shared/data/real/bgracing"
split() {  # name pattern...
  if [[ ! -f "$real/data.yaml" ]]; then
    echo "train_detector: no real set at $real (its data.yaml is missing); the finetune and" \
      "crossval stages need ../shared/data/real/bgracing beside the checkout" >&2
    exit 1
  fi
  local out="$work/real/$1"; shift
  rm -rf "$out"; mkdir -p "$out/images" "$out/labels"
  cp "$real/data.yaml" "$out/"
  for pat in "$@"; do
    for img in "$real"/images/$pat; do
      local stem; stem="$(basename "${img%.*}")"
      cp "$img" "$out/images/"
      cp "$real/labels/$stem.txt" "$out/labels/"
    done
  done
  "$cs" dataset prepare --data "$out" --scale 1 --stretch-x 1.78 --out "$out-prepared" --force
}
finetune() {  # run_dir held_out_name
  local run=$1 held=$2
  # Six synthetic sets ride along: fine-tuned on real runs alone the model forgot the small
  # orange cones those runs lack (held-out skidpad AP 0.004). Two skidpad recordings of the
  # data stage (rule cones, small and large orange), two of stage 3's (half of their orange
  # cones traffic cones, as the real set's are: held-out skidpad 0.601 -> 0.623 / 0.595 ->
  # 0.652 over two seeds, docs/detector.md), an autocross and the EUFS map.
  local synthetic=()
  for set in train-stereo-101 train-stereo-109 orange-stereo-141 orange-stereo-143 \
    train-stereo-102 train-stereo-106; do
    synthetic+=(--data "$work/prepared/$set")
  done
  train_run "$work/$run" --init "$root/models/detector/compact.pt" \
    --data "$work/real/$held-train-prepared" "${synthetic[@]}" --val "$work/real/$held-prepared" \
    --val-min-height 8 --epochs 24 --batch 8 --learning-rate 5e-4 --seed 2 --threads 2
}

if [[ " $stages " == *" finetune "* ]]; then
  # The shipped fine-tuned model: runs autox and skidpad train, run autox6 is held out.
  split autox6-train 'autox_*' 'skidpad*'
  split autox6 'autox6_*'
  finetune finetune autox6
  cp "$work/finetune/model.pt" "$root/models/detector/compact_finetuned_bgracing.pt"
  cp "$work/finetune/log.csv" "$root/models/detector/compact_finetuned_bgracing_train_log.csv"
  for m in synthetic_only:"$root/models/detector/compact.pt" finetuned:"$work/finetune/model.pt"; do
    "$cs" eval detector --model "${m#*:}" --data "$work/real/autox6" --min-height 8 \
      --input-scale 1.78 1 --json "$work/eval_holdout_autox6_${m%%:*}.json"
    "$cs" eval detector --model "${m#*:}" --data "$work/real/autox6" --min-height 8 \
      --input-scale 1.78 1 --near-pass 0 \
      --json "$work/eval_holdout_autox6_${m%%:*}_without_near_pass.json"
    # With an ignore mask over the car's body and the lap overlay (configs/masks/): what the
    # pipeline's detect.mono_ignore_mask would leave (docs/detector.md, "on the car itself").
    "$cs" eval detector --model "${m#*:}" --data "$work/real/autox6" --min-height 8 \
      --input-scale 1.78 1 --ignore-mask "$root/configs/masks/bgracing_autox6.png" \
      --json "$work/eval_holdout_autox6_${m%%:*}_masked.json"
  done
fi

if [[ " $stages " == *" crossval "* ]]; then
  # Optional, outside the recipe's time budget: the other way round, run skidpad (the only one
  # with small orange cones) held out and autox + autox6 training, so that the fine-tuned
  # figure does not rest on one held-out run.
  split skidpad-train 'autox_*' 'autox6_*'
  split skidpad 'skidpad*'
  finetune finetune_skidpad skidpad
  for m in synthetic_only:"$root/models/detector/compact.pt" finetuned:"$work/finetune_skidpad/model.pt"; do
    "$cs" eval detector --model "${m#*:}" --data "$work/real/skidpad" --min-height 8 \
      --input-scale 1.78 1 --json "$work/eval_holdout_skidpad_${m%%:*}.json"
    "$cs" eval detector --model "${m#*:}" --data "$work/real/skidpad" --min-height 8 \
      --input-scale 1.78 1 --near-pass 0 \
      --json "$work/eval_holdout_skidpad_${m%%:*}_without_near_pass.json"
  done
fi
