#!/usr/bin/env bash
# The keypoint recipe of models/keypoints/MODEL_CARD.md, from a clean checkout: simulate
# training, validation and test recordings, export the mono camera's cone crops with their
# exact keypoints (margin 0.2 of the box, the margin inference uses), train, evaluate on the
# held-out synthetic crops and the real AUEB crops.
# Every stage skips what is already there, so an interrupted run continues where it stopped
# (training resumes from its last checkpoint).
# Usage: scripts/train_keypoints.sh [WORK_DIR] [stage...]
#   stages: data train eval finetune (default: data train eval; finetune is the optional
#   fine-tuning on the real AUEB crops, three quarters of their frames, the rest held out)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
work="${1:-$root/work/keypoints}"
shift || true
stages="${*:-data train eval}"
cs="$root/build/apps/conesight/conesight"
tracks_dir="$root/../shared/data/tracks"
real="$root/../shared/data/real/aueb-keypoints"
mkdir -p "$work"

track_of() {
  case $(( $1 % 6 )) in
    4) echo acceleration ;;
    5) if [[ -f "$tracks_dir/eufs_big_track.csv" ]]; then echo "$tracks_dir/eufs_big_track.csv"; else echo autocross; fi ;;
    *) echo autocross ;;
  esac
}

make_split() {  # split first_seed last_seed frames
  local split=$1 first=$2 last=$3 frames=$4
  for seed in $(seq "$first" "$last"); do
    local rec="$work/recordings/$split-$seed"
    if [[ ! -f "$work/crops/$split-$seed/keypoints.csv" ]]; then
      echo "== $split seed $seed: $(track_of "$seed")"
      "$cs" simulate --track "$(track_of "$seed")" --seed "$seed" --frames "$frames" \
        --no-depth --out "$rec" --force -q
      "$cs" dataset export --recording "$rec" --format keypoints --margin 0.2 \
        --out "$work/crops/$split-$seed" --force
      rm -rf "$rec"
    fi
  done
}

# Seeds: training 200..229, validation 9200..9201, test 9300..9303 (disjoint from each other
# and from the detector's).
if [[ " $stages " == *" data "* ]]; then
  make_split train 200 229 40
  make_split val 9200 9201 20
fi

if [[ " $stages " == *" train "* ]]; then
  args=()
  for d in "$work"/crops/train-*; do args+=(--data "$d"); done
  for d in "$work"/crops/val-*; do args+=(--val "$d"); done
  resume=()
  if [[ -f "$work/train/checkpoint/state.json" ]]; then resume=(--resume); fi
  "$cs" train keypoints "${args[@]}" --config "$root/configs/train/keypoints.yaml" \
    --out "$work/train" "${resume[@]}"
  mkdir -p "$root/models/keypoints"
  cp "$work/train/model.pt" "$root/models/keypoints/keypoints.pt"
  cp "$work/train/log.csv" "$root/models/keypoints/keypoints_train_log.csv"
fi

if [[ " $stages " == *" eval "* ]]; then
  make_split test 9300 9303 20
  model="$root/models/keypoints/keypoints.pt"
  test_args=()
  for d in "$work"/crops/test-*; do test_args+=(--data "$d"); done
  mkdir -p "$root/models/keypoints/eval"
  "$cs" eval keypoints --model "$model" "${test_args[@]}" \
    --json "$root/models/keypoints/eval/synthetic_test.json" --plots "$work/plots_synthetic"
  "$cs" eval keypoints --model "$model" --data "$real" \
    --json "$root/models/keypoints/eval/aueb_real.json" --plots "$work/plots_aueb"
fi

if [[ " $stages " == *" finetune "* ]]; then
  # Split by source frame (frame % 4 == 0 held out), so no frame is on both sides.
  /usr/bin/python3 "$root/scripts/split_keypoints.py" "$real" "$work/real/aueb-train" \
    "$work/real/aueb-holdout" 4
  if [[ ! -f "$work/finetune/model.pt" ]]; then
    "$cs" train keypoints --data "$work/real/aueb-train" --val "$work/real/aueb-holdout" \
      --init "$root/models/keypoints/keypoints.pt" --config "$root/configs/train/keypoints.yaml" \
      --epochs 150 --batch 16 --learning-rate 1e-3 --out "$work/finetune"
  fi
  cp "$work/finetune/model.pt" "$root/models/keypoints/keypoints_finetuned_aueb.pt"
  cp "$work/finetune/log.csv" "$root/models/keypoints/keypoints_finetuned_aueb_train_log.csv"
  for m in keypoints keypoints_finetuned_aueb; do
    "$cs" eval keypoints --model "$root/models/keypoints/$m.pt" --data "$work/real/aueb-holdout" \
      --json "$root/models/keypoints/eval/aueb_holdout_$m.json" --plots "$work/plots_holdout_$m"
  done
fi
