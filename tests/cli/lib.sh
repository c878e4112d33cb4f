# Shared helpers for tests/cli/*_test.sh (sourced). Each test prints "ok:"/"FAIL:" lines,
# then a summary, and exits 1 if anything failed.
set -u
GUISE_BUILD_DIR=${GUISE_BUILD_DIR:-build}
GUISE_SOURCE_DIR=${GUISE_SOURCE_DIR:-.}
GUISED=$GUISE_BUILD_DIR/daemon/guised
GUISECTL=$GUISE_BUILD_DIR/tools/guisectl
CLIP=${GUISE_CACHE:-$HOME/.cache/guise}/data/carphone.mp4
T=$(mktemp -d "${TMPDIR:-/tmp}/guise-cli-XXXXXX")
trap 'rm -rf "$T"' EXIT
# A config home of our own, so a user's ~/.config/guise does not change the results.
export XDG_CONFIG_HOME=$T/xdg-config XDG_DATA_HOME=$T/xdg-data XDG_RUNTIME_DIR=$T/xdg-run
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
passed=0 failed=0
ok() { echo "ok: $*"; passed=$((passed + 1)); }
bad() { echo "FAIL: $*"; failed=$((failed + 1)); }
check() {  # check DESCRIPTION COMMAND...
  local what=$1; shift
  if "$@"; then ok "$what"; else bad "$what"; fi
}
finish() {
  echo "$(basename "$0" .sh): $passed passed, $failed failed"
  [ "$failed" = 0 ]
}
[ -f "$CLIP" ] || { echo "FAIL: $CLIP missing: run scripts/fetch-data"; exit 1; }
# probe FILE -> "width,height,pix_fmt,r_frame_rate,frames"
probe() {
  ffprobe -v error -count_frames -select_streams v:0 \
    -show_entries stream=width,height,pix_fmt,r_frame_rate,nb_read_frames -of csv=p=0 "$1"
}
json() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"; }
# wait_for SECONDS COMMAND...: polls a condition (not a timing assumption) up to a limit.
# wait_for's limits are bounds on how long an event may take, at the plain build's speed.
# A sanitizer build runs several times slower (ThreadSanitizer 5-15x, more on a loaded
# machine: guised took over 20 s to load its models there), so its bounds stretch by
# WAIT_SCALE; GUISE_TEST_WAIT_SCALE sets it for a slow machine.
if [ -n "${GUISE_TEST_WAIT_SCALE:-}" ]; then
  WAIT_SCALE=$GUISE_TEST_WAIT_SCALE
elif [ -n "${GUISE_SANITIZED:-}" ]; then
  WAIT_SCALE=6
else
  WAIT_SCALE=1
fi
wait_for() {
  local limit=$(($1 * WAIT_SCALE)); shift
  local end=$((SECONDS + limit))
  until "$@"; do
    [ $SECONDS -ge $end ] && return 1
    sleep 0.05
  done
}
