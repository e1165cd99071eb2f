#!/usr/bin/env bash
# Installs every dependency conesight needs from Debian's packages.
# Idempotent and non-interactive: safe to run on a fresh machine and again later.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libopencv-dev            # calib3d, dnn, imgproc, imgcodecs, videoio
  libeigen3-dev            # small fixed-size linear algebra
  libyaml-cpp-dev          # rig and pipeline configuration files
  nlohmann-json3-dev       # ground truth, indices, JSON reports
  libcli11-dev             # the conesight command line
  libgtest-dev libgmock-dev googletest  # unit tests
  libbenchmark-dev         # benchmarks
  libgoogle-perftools-dev  # tcmalloc_minimal (libtorch is 2-4x slower with glibc malloc)
  libtorch-dev             # training and inference of the networks
  clang-format             # the layout check among the tests (scripts/check_format.sh)
  python3                  # the doc-comment check among the tests (scripts/check_doc_comments.py)
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "setup: done"
