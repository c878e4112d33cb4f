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
# Options and config values refused at start, each with what is allowed (exit 64, not an
# abort from an uncaught exception, not a silent exit).
expect_error64() {  # expect_error64 DESCRIPTION PATTERN guised-args...
  local what=$1 pattern=$2; shift 2
  timeout 30 "$GUISED" "$@" >"$T/out" 2>"$T/err"
  local rc=$?
  if [ $rc = 64 ] && grep -q -- "$pattern" "$T/err"; then ok "$what"; else bad "$what (exit $rc): $(cat "$T/err")"; fi
}
RUN=(--source "replay:$CLIP" --sink "y4m:$T/a.y4m")
expect_error64 "--size too large for an int" "--size 99999999999x1: width 99999999999 is out of range: write an even width from 16 to 7680 and an even height from 16 to 4320" \
  --size 99999999999x1 "${RUN[@]}"
expect_error64 "--size height over 4320" "height 4322 is out of range" --size 1280x4322 "${RUN[@]}"
expect_error64 "--log-level bogus says so (logging was off)" "--log-level bogus: use trace, debug, info" \
  --log-level bogus "${RUN[@]}"
expect_error64 "--frames -1 is refused" "--frames -1: the count cannot be negative" --frames -1 "${RUN[@]}"
expect_error64 "--frames 0x10 is not a count" "--frames 0x10: '0x10' is not a whole number" --frames 0x10 "${RUN[@]}"
printf '[tracking]\nsmoothing = 2000\n' >"$T/smooth.toml"
expect_error64 "smoothing = 2000: file:line: key: the range" \
  "smooth.toml:2:13: tracking.smoothing: 2000 is out of range: expected a number greater than 0 and at most 1000" \
  --config "$T/smooth.toml" "${RUN[@]}"
printf '[avatar]\ndirectory = "/etc/passwd"\n' >"$T/dir.toml"
expect_error64 "avatar.directory must be a folder" \
  'dir.toml:2:13: avatar.directory: "/etc/passwd" is a regular file, not a folder' --config "$T/dir.toml" "${RUN[@]}"
printf '[render]\nbackground = "/dev/zero"\n' >"$T/bg.toml"
expect_error64 "render.background must be a regular image file" \
  'bg.toml:2:14: render.background: "/dev/zero" is a character device, not a regular image file' \
  --config "$T/bg.toml" "${RUN[@]}"
mkfifo "$T/fifo.toml"
timeout 30 "$GUISED" --config "$T/fifo.toml" "${RUN[@]}" >"$T/out" 2>"$T/err"
rc=$?
check "--config FIFO is refused at once, not waited on (exit $rc)" test $rc = 74
check "--config FIFO: the message names the path" grep -q "$T/fifo.toml is a fifo, not a regular file" "$T/err"
timeout 30 "$GUISED" --stats /nonexistent-dir/stats.json "${RUN[@]}" >"$T/out" 2>"$T/err"
rc=$?
check "an unwritable --stats is refused at start (exit $rc)" test $rc = 74
check "... naming the path" grep -q -- "--stats /nonexistent-dir/stats.json: cannot create" "$T/err"
check "no output file was left by any failed start" test ! -e "$T/a.y4m" -a ! -e "$T/a.y4m.partial"
# A relative --socket is taken relative to the working folder (it said '"": cannot create
# the socket directory').
guised_abs=$(realpath "$GUISED")
(cd "$T" && timeout 60 "$guised_abs" --socket rel.sock --frames 3 --size 64x48 --source "replay:$CLIP" \
  --sink "y4m:$T/rel.y4m" --stats /dev/null) >"$T/out" 2>"$T/err"
rc=$?
check "--socket rel.sock works (exit $rc)" test $rc = 0
check "--socket rel.sock is served at its absolute path" grep -q "control: $T/rel.sock" "$T/err"
check "--stats /dev/null leaves /dev/null a device" test -c /dev/null
if [ -z "$(ls /dev/video* 2>/dev/null)" ]; then
  expect_error "no camera and no --source" "no camera found" --sink "y4m:$T/a.y4m"
fi
"$GUISED" --bogus-option >/dev/null 2>"$T/err"
check "unknown option: usage error 64" test $? = 64
"$GUISED" --help >"$T/help"
check "--help exits 0" test $? = 0
check "--help lists the options" grep -q -- "--source" "$T/help"
finish
