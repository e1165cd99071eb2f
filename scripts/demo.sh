#!/usr/bin/env bash
# Sets up a fresh machine, builds conesight and runs `conesight demo`: simulates one lap of a
# default autocross track with the paper's rig (fixed seed), runs the full perception
# pipeline with the shipped models and writes a report (report.html, plots, summary.json).
# Usage: scripts/demo.sh [OUT_DIR]   (default: demo_out)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:-demo_out}"
cd "$root"
jobs="$(nproc 2>/dev/null || echo 2)"

bash scripts/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j "$jobs" --target conesight

./build/apps/conesight/conesight demo --out "$out"
echo "demo: report in $out/report.html"
