#!/usr/bin/python3
"""Splits a Label Studio keypoint set (ann.json + images/) into two sets by source frame, so
that crops of one frame never land on both sides. Crops are named amz_NNNNN_x1_y1_x2_y2.jpg
(../shared/data/real/README.md): frame NNNNN goes to the held-out side when NNNNN % MOD == 0.

Usage: scripts/split_keypoints.py SRC_DIR TRAIN_DIR HOLDOUT_DIR [MOD]
Each output gets its own ann.json and an images/ link to SRC_DIR/images.
"""
import json
import os
import sys


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    src, train_dir, hold_dir = sys.argv[1:4]
    mod = int(sys.argv[4]) if len(sys.argv) == 5 else 4
    ann_path = os.path.join(src, "ann.json")
    try:
        with open(ann_path) as f:
            entries = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"{ann_path}: {e}")
    sides = {train_dir: [], hold_dir: []}
    for e in entries:
        name = os.path.basename(e.get("img", ""))
        parts = name.split("_")
        if len(parts) < 2 or not parts[1].isdigit():
            sys.exit(f"{ann_path}: crop name '{name}' does not carry a frame number")
        sides[hold_dir if int(parts[1]) % mod == 0 else train_dir].append(e)
    for out, chosen in sides.items():
        os.makedirs(out, exist_ok=True)
        with open(os.path.join(out, "ann.json"), "w") as f:
            json.dump(chosen, f)
        link = os.path.join(out, "images")
        if not os.path.islink(link):
            os.symlink(os.path.abspath(os.path.join(src, "images")), link)
        print(f"{out}: {len(chosen)} crops")


if __name__ == "__main__":
    main()
