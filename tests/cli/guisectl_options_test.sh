#!/usr/bin/env bash
# guisectl's own option checks (no daemon needed): replay's size, rate and profile
# options, calibrate's exclusive options, the log level; and every command's --help exits 0.
. "$(dirname "$0")/lib.sh"

expect_usage() {  # expect_usage DESCRIPTION EXIT PATTERN guisectl-args...
  local what=$1 want=$2 pattern=$3; shift 3
  "$GUISECTL" "$@" >"$T/out" 2>"$T/err"
  local rc=$?
  if [ $rc = "$want" ] && grep -q -- "$pattern" "$T/err"; then ok "$what"; else bad "$what (exit $rc): $(cat "$T/err")"; fi
}
# The y4m header took any rate, F0:1 and F-1:1 included.
for fps in 0 -1 1000000 241; do
  expect_usage "replay --fps $fps is refused" 64 "--fps $fps: the frame rate must be a whole number from 1 to 240" \
    replay "$CLIP" --out "$T/x.y4m" --fps "$fps" -q
done
check "no output was written for a refused rate" test ! -e "$T/x.y4m" -a ! -e "$T/x.y4m.partial"
expect_usage "replay --size 99999999999x1: an error, not an abort" 64 \
  "--size 99999999999x1: width 99999999999 is out of range: write an even width from 16 to 7680 and an even height from 16 to 4320" \
  replay "$CLIP" --out "$T/x.y4m" --size 99999999999x1 -q
expect_usage "replay --size 320x4322 is refused" 64 "height 4322 is out of range" \
  replay "$CLIP" --out "$T/x.y4m" --size 320x4322 -q
expect_usage "replay --background /dev/zero: not a regular image file (was \"not found\")" 64 \
  '"/dev/zero" is a character device, not a regular image file' \
  replay "$CLIP" --out "$T/x.y4m" --background /dev/zero -q
"$GUISECTL" replay "$CLIP" --out "$T/ok.y4m" --size 64x48 --fps 240 -q
check "replay --fps 240 is taken" test "$(probe "$T/ok.y4m" | cut -d, -f1-4)" = "64,48,yuv420p,240/1"

# Refused before connecting (no daemon runs here: that would be exit 3).
expect_usage "calibrate --expressions with --reset is refused" 2 "excludes" \
  calibrate --expressions --reset
expect_usage "replay --capture-expressions needs --save-profile" 64 \
  "--capture-expressions needs --save-profile FILE" \
  replay "$CLIP" --out "$T/x.y4m" --capture-expressions joy -q
mkdir "$T/folder.json"
expect_usage "replay --save-profile onto a folder is refused before the replay" 64 \
  "--save-profile: $T/folder.json: is a folder, not a profile file" \
  replay "$CLIP" --out "$T/x.y4m" --save-profile "$T/folder.json" -q
check "... and writes no output" test ! -e "$T/x.y4m"
expect_usage "calibrate --bogus is refused" 2 "not expected: --bogus" calibrate --bogus
expect_usage "--log-level bogus is refused with the levels" 2 "bogus not in {trace,debug,info,warn,error,critical,off}" \
  --log-level bogus status

# --help everywhere: the top level, every subcommand it lists, and theirs.
"$GUISECTL" --help >"$T/help"
check "guisectl --help exits 0" test $? = 0
subcommands() { sed -n '/^Subcommands:/,$p' | sed -n 's/^  \([a-z][a-z-]*\) .*/\1/p'; }
subs=$(subcommands <"$T/help")
check "guisectl --help lists its subcommands" test "$(echo "$subs" | wc -w)" -ge 10
for sub in $subs; do
  "$GUISECTL" "$sub" --help >"$T/help-sub" 2>&1
  check "guisectl $sub --help exits 0" test $? = 0
  for inner in $(subcommands <"$T/help-sub"); do
    "$GUISECTL" "$sub" "$inner" --help >/dev/null 2>&1
    check "guisectl $sub $inner --help exits 0" test $? = 0
  done
done
"$GUISECTL" --version >/dev/null
check "guisectl --version exits 0" test $? = 0
"$GUISED" --help >/dev/null
check "guised --help exits 0" test $? = 0
"$GUISED" --version >/dev/null
check "guised --version exits 0" test $? = 0

# The control client links the protocol only; the offline tools are guisectl-offline's.
ldd "$GUISECTL" >"$T/ldd"
check "guisectl loads no dlib, OpenCV, OpenGL or GLFW (ldd)" \
  sh -c "! grep -Ei 'dlib|opencv|libGL|libEGL|glfw' '$T/ldd'"
# guised renders with EGL/GLES when it can, but the preview window (GLFW, desktop GL) is a
# module it loads only when a preview is asked for. Its own NEEDED entries (readelf): ldd
# also lists Debian's libopencv_core, built with OpenGL support, which needs libGLX.
readelf -d "$GUISED" >"$T/needed-guised"
check "guised links no GLFW and no desktop GL (libGL, libGLX): the preview is a module (readelf)" \
  sh -c "grep -q NEEDED '$T/needed-guised' && ! grep -Ei 'NEEDED.*(glfw|libGL\.so|libGLX)' '$T/needed-guised'"
check "the preview module is built where guised looks for it" \
  test -f "$(dirname "$GUISED")/../lib/guise/modules/guise-preview.so"
check "guisectl-offline is built beside guisectl" test -x "$(dirname "$GUISECTL")/guisectl-offline"
"$GUISECTL" --log-level error replay --help >"$T/replay-help"
check "guisectl replay reaches the offline tools (its options are listed)" grep -q -- "--framing" "$T/replay-help"
mkdir -p "$T/lonely" && cp "$GUISECTL" "$T/lonely/guisectl"
"$T/lonely/guisectl" track x --csv y 2>"$T/lonely-err"
rc=$?
if [ -x "$(grep -o '/[^ ]*guisectl-offline' "$T/lonely-err" | head -n 1)" ]; then
  check "guisectl beside no guisectl-offline runs the installed one" test $rc -ne 0
else
  check "guisectl without guisectl-offline: exit 69, saying what is missing" \
    sh -c "test $rc = 69 && grep -q 'offline tools' '$T/lonely-err'"
fi
finish
