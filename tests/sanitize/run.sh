#!/usr/bin/env bash
# run.sh asan|tsan: builds guise with sanitizers in a build tree of its own
# (BUILD/sanitize/asan or BUILD/sanitize/tsan, GUISE_SANITIZE, docs/testing.md) and runs the
# tests each one checks:
#   asan  AddressSanitizer, LeakSanitizer and UBSan: every unit test (ctest label unit) and
#         every CLI test (label cli), which drive the real guised and guisectl;
#   tsan  ThreadSanitizer: the threaded code: the IPC server's unit tests (its own threads
#         and clients), the engine's (lib/runtime: its threads over a test source and
#         sink), and the CLI tests that run the daemon's engine (capture, processing,
#         detection and output threads, control hand-over, reload, stalls). The pipeline's
#         unit tests start no thread (the detection thread is the engine's), so they are
#         AddressSanitizer's only: under TSan they took 330 s and could find nothing.
# Only what the run needs is built (no benchmarks, no slow tests, no training tools): the
# model rebuilds (*.CommittedFileIsWhatTheToolBuilds) are slow tests, the plain build's. Every
# process writes its reports to BUILD/sanitize/MODE/reports/; the run fails when a test
# fails or when any report was written, also from a process whose exit status a test
# expected to be an error. Registered as ctest sanitize.asan and sanitize.tsan (label
# sanitize); ccache is used when installed, so a second run rebuilds only what changed.
set -euo pipefail
mode=${1:?usage: run.sh asan|tsan}
src=${GUISE_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
main=${GUISE_BUILD_DIR:-$src/build}
dir=$main/sanitize/$mode
reports=$dir/reports
supp=$src/tests/sanitize
say() { echo "sanitize.$mode: $*"; }

case $mode in
  asan)
    flavour=address,undefined
    unit_bins=(guise_core_test guise_config_test guise_io_test guise_track_test
               guise_avatar_test guise_transfer_test guise_render_test guise_ipc_test
               guise_pipeline_test guise_runtime_test)
    cli_tests=() ;;  # every tests/cli/*_test.sh
  tsan)
    flavour=thread
    unit_bins=(guise_ipc_test guise_runtime_test)
    cli_tests=(daemon_control daemon_outputs daemon_profile daemon_reload daemon_settings
               daemon_stall daemon_socket_activation) ;;
  *) echo "run.sh: unknown mode '$mode': use asan or tsan" >&2; exit 64 ;;
esac

launcher=()
if command -v ccache >/dev/null; then  # as scripts/setup: shared between clones
  via="env;CCACHE_BASEDIR=$src;CCACHE_NOHASHDIR=1;ccache"
  launcher=("-DCMAKE_CXX_COMPILER_LAUNCHER=$via" "-DCMAKE_C_COMPILER_LAUNCHER=$via")
fi
# -O1 -g1 (line tables): readable reports, and it compiles in about half the time of -O2 -g.
say "configuring $dir (GUISE_SANITIZE=$flavour${launcher:+, ccache})"
cmake -S "$src" -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1" \
  "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -g1" \
  -DGUISE_SANITIZE=$flavour -DGUISE_BUILD_BENCH=OFF "${launcher[@]}" >/dev/null
say "building guised, guisectl, guisectl-offline and ${#unit_bins[@]} unit-test programs"
start=$SECONDS
if ! cmake --build "$dir" -j "$(nproc)" --target guised guisectl guisectl-offline "${unit_bins[@]}" \
    >"$dir/build.log" 2>&1; then
  grep -E -A12 "^FAILED|error:" "$dir/build.log" | head -n 60
  say "FAIL: the $mode build failed (the whole log: $dir/build.log)"
  exit 1
fi
say "built in $((SECONDS - start)) s"

rm -rf "$reports" && mkdir -p "$reports"
# halt_on_error with no recovery: the first report ends the process with exit status 86.
common="halt_on_error=1:exitcode=86:log_path=$reports/report"
export ASAN_OPTIONS="$common:detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1"
# A leak does not change the exit status (exitcode=0): the report it writes is judged below,
# where a leak no frame of which is named (an unloaded library's) is told apart.
export LSAN_OPTIONS="exitcode=0:suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="$common:print_stacktrace=1"
export TSAN_OPTIONS="$common:second_deadlock_stack=1:suppressions=$supp/tsan.supp"
# OpenCV's TBB workers hand their buffers back through atomics inside TBB and OpenCV, which
# are not instrumented: ThreadSanitizer cannot see that hand-over and calls the buffer's
# later free a race, wherever it happens. Under TSan, OpenCV runs without workers (guised,
# guisectl-offline and the engine's tests honour OpenCV's OPENCV_FOR_THREADS_NUM,
# lib/core/opencv_threads.hpp); guise's own threads are all still there.
if [ "$mode" = tsan ]; then export OPENCV_FOR_THREADS_NUM=1; fi
# Checks that bound wall time (the avatar switch <= 100 ms) do not hold under a sanitizer's
# slowdown; they say so and are left to the plain build.
export GUISE_SANITIZED=$mode
export GUISE_SOURCE_DIR=$src GUISE_BUILD_DIR=$dir
# The test data the plain build's tests use (models come from the source tree).
export GUISE_TEST_SOURCE_DIR=$src

failed=0
for b in "${unit_bins[@]}"; do
  bin=$dir/tests/$b
  say "$b"
  status=0
  "$bin" --gtest_brief=1 >"$reports/$b.log" 2>&1 || status=$?
  case $status in
    0) ;;
    77) say "$b skipped" ;;
    *) failed=$((failed + 1)); say "FAIL: $b exited $status"; tail -n 40 "$reports/$b.log" ;;
  esac
done

if [ ${#cli_tests[@]} = 0 ]; then
  for t in "$src"/tests/cli/*_test.sh; do
    case $t in *_slow_test.sh) continue ;; esac  # the slow tier is the plain build's
    cli_tests+=("$(basename "$t" _test.sh)")
  done
fi
for t in "${cli_tests[@]}"; do
  say "cli.$t"
  status=0
  bash "$src/tests/cli/${t}_test.sh" >"$reports/cli.$t.log" 2>&1 || status=$?
  case $status in
    0) ;;
    77) say "cli.$t skipped: $(tail -n 1 "$reports/cli.$t.log")" ;;
    *) failed=$((failed + 1)); say "FAIL: cli.$t exited $status"; grep -E "^FAIL" "$reports/cli.$t.log" | head -n 20 ;;
  esac
done

# A leak report none of whose stacks has a single named frame is an allocation made inside
# a library that was unloaded before the check at exit: Mesa's GLX loader dlopen()s its
# driver and dlclose()s it at exit, and glibc's link maps for it stay behind. Every frame
# of guise's own code is named (-g1), so a leak of ours can never look like this; such
# reports are listed, not counted. (The exact unwinder, fast_unwind_on_malloc=0, would let
# LeakSanitizer see that ld.so made them, but it deadlocks in libgcc's unwinder when
# llvmpipe registers its JIT code.)
for f in "$reports"/report.*; do
  [ -f "$f" ] || continue
  grep -q "ERROR: LeakSanitizer" "$f" || continue
  if ! grep -E "^ +#[1-9][0-9]* 0x[0-9a-f]+ " "$f" | grep -q " in "; then
    say "not counted: $(basename "$f"): $(grep -m1 SUMMARY "$f" | sed 's/^SUMMARY: //') with no named frame (an unloaded library's allocation)"
    mv "$f" "$reports/unattributed.$(basename "$f")"
  fi
done
mapfile -t found < <(find "$reports" -name 'report.*' -type f | sort)
if [ ${#found[@]} -gt 0 ]; then
  say "FAIL: ${#found[@]} sanitizer report(s):"
  for f in "${found[@]}"; do echo "--- $f"; head -n 60 "$f"; done
  failed=$((failed + ${#found[@]}))
fi
if [ "$failed" -gt 0 ]; then
  say "$failed failure(s)"
  exit 1
fi
say "no reports; ${#unit_bins[@]} unit-test programs and ${#cli_tests[@]} CLI tests passed"
