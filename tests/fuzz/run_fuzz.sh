#!/usr/bin/env bash
# run_fuzz.sh NAME SOURCES [PKGS] [LIBS] [CFLAGS]: builds tests/fuzz/NAME_fuzz.cpp with the
# guise sources it needs (SOURCES, ';'-separated paths under the source tree) using clang,
# libFuzzer, ASan and UBSan (leak checking on), then runs it for a fixed time from the
# committed seeds in tests/fuzz/corpus/NAME/ (every seed is replayed first, so a crash kept
# there stays a regression test). PKGS are pkg-config modules (cflags and libs), LIBS and
# CFLAGS extra flags. Fails on any crash, leak, timeout or sanitizer report; the input that
# did it is saved as BUILD/fuzz/NAME/crash-* (replay: BUILD/fuzz/NAME/NAME_fuzz FILE).
# Registered by guise_fuzz() in tests/fuzz/fuzz.cmake; GUISE_FUZZ_TIME=S changes the run time.
set -euo pipefail
name=${1:?usage: run_fuzz.sh NAME SOURCES [PKGS] [LIBS] [CFLAGS]}
IFS=';' read -ra sources <<<"${2:-}"
IFS=';' read -ra pkgs <<<"${3:-}"
IFS=';' read -ra libs <<<"${4:-}"
IFS=';' read -ra cflags <<<"${5:-}"
src=${GUISE_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
out=${GUISE_BUILD_DIR:-$src/build}/fuzz/$name
seconds=${GUISE_FUZZ_TIME:-15}
bin=$out/${name}_fuzz
seeds=$src/tests/fuzz/corpus/$name
mkdir -p "$out/corpus"
command -v clang++ >/dev/null || { echo "clang++ missing: run scripts/setup"; exit 1; }
[ -d "$seeds" ] || { echo "$seeds missing: every fuzzer needs a seed corpus"; exit 1; }

# Each source is compiled to its own object in BUILD/fuzz/NAME/obj (in parallel), rebuilt only
# when it or a header it includes (its -MMD dependency file) is newer; then linked.
flags=(-std=c++20 -O1 -gline-tables-only -fsanitize=fuzzer,address,undefined
       -fno-sanitize-recover=undefined -I"$src/lib")
pc_cflags=() pc_libs=()
if [ ${#pkgs[@]} -gt 0 ]; then
  read -ra pc_cflags <<<"$(pkg-config --cflags "${pkgs[@]}")"
  read -ra pc_libs <<<"$(pkg-config --libs "${pkgs[@]}")"
fi
objdir=$out/obj
# Other flags or sources than last time (fuzz.cmake changed): start again.
signature="${flags[*]} ${pc_cflags[*]} ${cflags[*]} | ${sources[*]} | ${pc_libs[*]} ${libs[*]}"
if [ "$(cat "$out/flags" 2>/dev/null)" != "$signature" ]; then
  rm -rf "$objdir" "$bin"
  printf '%s' "$signature" >"$out/flags"
fi
mkdir -p "$objdir"
stale() {  # stale OBJECT: missing, or older than one of its prerequisites
  [ -f "$1" ] && [ -f "$1.d" ] || return 0
  local d
  for d in $(sed -e 's/\\$//' -e 's/^[^:]*://' "$1.d"); do
    [ "$d" -nt "$1" ] && return 0
  done
  return 1
}
objects=() jobs=() start=$SECONDS
for f in "$src/tests/fuzz/${name}_fuzz.cpp" "${sources[@]/#/$src/}"; do
  o=$objdir/$(realpath --relative-to="$src" "$f" | tr / _).o
  objects+=("$o")
  if stale "$o"; then
    clang++ "${flags[@]}" "${pc_cflags[@]}" "${cflags[@]}" -MMD -MF "$o.d" -c "$f" -o "$o.tmp" &&
      mv "$o.tmp" "$o" &
    jobs+=($!)
  fi
done
for j in "${jobs[@]}"; do wait "$j" || { echo "fuzz.$name: compiling failed"; exit 1; }; done
if [ ! -x "$bin" ] || [ ${#jobs[@]} -gt 0 ]; then
  clang++ "${flags[@]}" "${objects[@]}" "${pc_libs[@]}" "${libs[@]}" -o "$bin.tmp"
  mv "$bin.tmp" "$bin"
  echo "fuzz.$name: built ${#jobs[@]} objects and linked in $((SECONDS - start)) s"
fi

# New inputs go to BUILD/fuzz/NAME/corpus (the first folder); the committed seeds are only read.
log=$out/last.log
rc=0
ASAN_OPTIONS=detect_leaks=1 "$bin" -max_total_time="$seconds" -seed=1 -max_len=${GUISE_FUZZ_MAX_LEN:-4096} \
  -timeout=10 -rss_limit_mb=2048 -artifact_prefix="$out/" "$out/corpus" "$seeds" >"$log" 2>&1 || rc=$?
if [ $rc != 0 ]; then
  tail -n 60 "$log"
  echo "fuzz.$name: FAILED (exit $rc); the input is in $out/ (crash-*, leak-*, timeout-*, oom-*)"
  exit 1
fi
tail -n 3 "$log"
