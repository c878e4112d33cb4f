#!/usr/bin/env bash
# Bad input: a clear one-line error naming what and where, a non-zero exit, no crash,
# nothing half-written.
. "$(dirname "$0")/lib.sh"

expect_error() {  # expect_error DESCRIPTION PATTERN guised-args...
  local what=$1 pattern=$2; shift 2
  "$GUISED" "$@" >"$T/out" 2>"$T/err"
  local rc=$?
  if [ $rc -ne 0 ] && [ $rc -lt 128 ] && grep -q -- "$pattern" "$T/err"; then
    ok "$what (exit $rc)"
  else
    bad "$what (exit $rc): $(cat "$T/err")"
  fi
}
expect_error "missing recording" "/nonexistent.mp4: no such file" \
  --source replay:/nonexistent.mp4 --sink "y4m:$T/a.y4m"
printf 'not a video at all' >"$T/corrupt.mp4"
expect_error "corrupt recording" "corrupt.mp4: FFmpeg cannot open" \
  --source "replay:$T/corrupt.mp4" --sink "y4m:$T/a.y4m"
expect_error "unwritable output" "/nonexistent-dir/out.y4m: cannot create" \
  --source "replay:$CLIP" --sink y4m:/nonexistent-dir/out.y4m
expect_error "unknown source kind" "unknown kind 'webcam'" --source webcam:0 --sink "y4m:$T/a.y4m"
expect_error "unknown sink kind" "unknown kind 'rtmp'" --source "replay:$CLIP" --sink rtmp:x
expect_error "bad --size" "write WIDTHxHEIGHT" --size big --source "replay:$CLIP" --sink "y4m:$T/a.y4m"
expect_error "odd output size" "even" --size 321x240 --source "replay:$CLIP" --sink "y4m:$T/a.y4m"
expect_error "unknown avatar" "avatar 'nobody' not found" --avatar nobody --source "replay:$CLIP" \
  --sink "y4m:$T/a.y4m"
expect_error "missing explicit config" "nonexistent.toml" --config "$T/nonexistent.toml" \
  --source "replay:$CLIP" --sink "y4m:$T/a.y4m"
printf '[camera]\nfps = 30\nfsp = 2\n[output]\nwidth = "wide"\n' >"$T/bad.toml"
expect_error "unknown config key: file:line and a suggestion" "bad.toml:3:1: unknown key camera.fsp; did you mean camera.fps?" \
  --config "$T/bad.toml" --source "replay:$CLIP" --sink "y4m:$T/a.y4m"
expect_error "wrongly typed config value: file:line" "bad.toml:5:9: output.width" \
  --config "$T/bad.toml" --source "replay:$CLIP" --sink "y4m:$T/a.y4m"
check "no output file was left by any failed start" test ! -e "$T/a.y4m" -a ! -e "$T/a.y4m.partial"
if [ -z "$(ls /dev/video* 2>/dev/null)" ]; then
  expect_error "no camera and no --source" "no camera found" --sink "y4m:$T/a.y4m"
fi
"$GUISED" --bogus-option >/dev/null 2>"$T/err"
check "unknown option: usage error 64" test $? = 64
"$GUISED" --help >"$T/help"
check "--help lists the options" grep -q -- "--source" "$T/help"
finish
