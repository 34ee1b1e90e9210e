#!/usr/bin/env bash
# Builds the libFuzzer targets in fuzz/ (clang-14, ASan + UBSan), writes their seed corpora and
# runs each target for a while.
#
#   bash tools/fuzz.sh [SECONDS] [BUILD_DIR]
#
# SECONDS: per target (default 60). BUILD_DIR: default build-fuzz (git-ignored). The corpora are
# generated into a scratch folder (fuzz/make_corpus.py) that is removed afterwards, so the
# repository is never modified. Each target's log is BUILD_DIR/fuzz_<target>.log; a crashing
# input is saved as BUILD_DIR/crashes/fuzz_<target>-crash-<sha1> (or -leak-, -timeout-, -oom-;
# that folder holds only the latest run's), and the script exits 1. CANOPY_FUZZ_CXX picks the
# compiler (default clang++-14); CANOPY_FUZZ_ARGS adds libFuzzer options. Needs the Debian
# packages clang-14, libclang-rt-14-dev and python3.
set -euo pipefail

seconds=${1:-60}
cd "$(dirname "$0")/.."
build=${2:-build-fuzz}
cxx=${CANOPY_FUZZ_CXX:-clang++-14}

cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER="$cxx" -DCANOPY_FUZZ=ON >/dev/null
cmake --build "$build" --target canopy_fuzzers -j2

scratch=$(mktemp -d "${TMPDIR:-/tmp}/canopy-fuzz.XXXXXX")
trap 'rm -rf "$scratch"' EXIT
python3 fuzz/make_corpus.py "$scratch/corpus"
rm -rf "$build/crashes"  # only this run's crashes
mkdir -p "$build/crashes"

export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1}
status=0
for target in scene ray_io; do
  case $target in scene) dict=fuzz/gltf.dict ;; ray_io) dict=fuzz/ray_io.dict ;; esac
  log=$build/fuzz_$target.log
  mkdir -p "$scratch/tmp_$target"
  echo "fuzz: fuzz_$target for ${seconds}s (log: $log)"
  # TMPDIR: where the target writes its input file; stdin from /dev/null, so that a buffer
  # URI naming /dev/stdin cannot block.
  if TMPDIR="$scratch/tmp_$target" "$build/fuzz_$target" \
      -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -dict="$dict" -print_final_stats=1 \
      -artifact_prefix="$build/crashes/fuzz_$target-" ${CANOPY_FUZZ_ARGS:-} \
      "$scratch/corpus/$target" </dev/null >"$log" 2>&1; then
    grep -E '^#[0-9]+[[:space:]]+DONE' "$log" | tail -1 | sed "s/^/fuzz: fuzz_$target: /" || true
  else
    status=1
    echo "fuzz: fuzz_$target FAILED; the end of its log:" >&2
    grep -v '^"' "$log" | tail -n 60 >&2
  fi
done
if [ "$status" -ne 0 ]; then
  echo "fuzz: crashing inputs are in $build/crashes/" >&2
fi
exit "$status"
