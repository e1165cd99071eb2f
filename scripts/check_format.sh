#!/usr/bin/env bash
# Fails, naming each file, when a C++ source is not laid out as .clang-format says.
# Usage: scripts/check_format.sh [CLANG_FORMAT]   (run from anywhere; checks the whole tree)
# Fix what it reports with: clang-format -i FILE
set -euo pipefail
cd "$(dirname "$0")/.."
cf="${1:-clang-format}"
if ! command -v "$cf" >/dev/null; then
  echo "check_format: $cf not found (scripts/setup.sh installs clang-format)" >&2
  exit 2
fi
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files -- '*.cpp' '*.h')
else
  mapfile -t files < <(find apps bench include src tests -name '*.cpp' -o -name '*.h')
fi
# One run over all files (a process per file takes ~20 s); its warnings name the files.
rc=0
out=$("$cf" --dry-run --Werror "${files[@]}" 2>&1) || rc=$?
mapfile -t bad < <(printf '%s\n' "$out" |
  sed -n 's/^\([^:]*\):[0-9]*:[0-9]*: error: .*clang-format-violations.*/\1/p' | sort -u)
if [ "$rc" -ne 0 ] && [ ${#bad[@]} -eq 0 ]; then
  echo "check_format: $cf failed (exit $rc):" >&2
  printf '%s\n' "$out" | head -20 >&2
  exit 2
fi
if [ ${#bad[@]} -gt 0 ]; then
  echo "check_format: ${#bad[@]} of ${#files[@]} files differ from .clang-format ($("$cf" --version)):" >&2
  printf '  %s\n' "${bad[@]}" >&2
  echo "fix with: clang-format -i FILE" >&2
  exit 1
fi
echo "check_format: ${#files[@]} files as .clang-format lays them out"
