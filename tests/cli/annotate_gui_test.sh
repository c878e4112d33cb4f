#!/usr/bin/env bash
# `guisectl annotate` driven for real: a private Xvfb display, real mouse and key events
# from xdotool (XTEST), the saved avatar.json checked. Skips (77) only without Xvfb.
. "$(dirname "$0")/lib.sh"

XVFB=/usr/bin/Xvfb
[ -x "$XVFB" ] || { echo "SKIP: no Xvfb (apt-get install xvfb)"; exit 77; }
command -v xdotool >/dev/null || {
  echo "FAIL: xdotool missing: apt-get install xdotool (scripts/debian-packages.txt)"; exit 1; }

xvfb_pid= app_pid=
cleanup() {
  [ -n "$app_pid" ] && kill "$app_pid" 2>/dev/null
  [ -n "$xvfb_pid" ] && kill "$xvfb_pid" 2>/dev/null && wait "$xvfb_pid" 2>/dev/null
  rm -rf "$T"
}
trap cleanup EXIT

IMG=$T/toon.png  # a drawn, non-human face: the tracker finds nothing in it
ffmpeg -v error -f lavfi -i "color=c=orange:s=320x240,drawbox=x=100:y=50:w=120:h=140:color=green:t=fill" \
  -frames:v 1 "$IMG" || { echo "FAIL: cannot make the test image"; exit 1; }
PKG=$XDG_DATA_HOME/guise/avatars/toon
LOG=$T/annotate.log

# Without a display: a clear message and EX_UNAVAILABLE, before any face detection.
out=$(env -u DISPLAY -u WAYLAND_DISPLAY "$GUISECTL" annotate "$IMG" 2>&1); rc=$?
check "no display: exit status 69 (got $rc)" test "$rc" = 69
check "no display: says a graphical session is needed" grep -q "needs a graphical session" <<<"$out"
check "no display: suggests xvfb-run for tests" grep -q "xvfb-run" <<<"$out"
check "no display: nothing saved" test ! -e "$PKG"

# Xvfb says its display number on -displayfd once it accepts clients.
exec 3>"$T/display"
"$XVFB" -displayfd 3 -screen 0 1280x720x24 -nolisten tcp -noreset >/dev/null 2>&1 &
xvfb_pid=$!
exec 3>&-
wait_for 30 test -s "$T/display" || { echo "FAIL: Xvfb did not start"; exit 1; }
export DISPLAY=:$(head -n1 "$T/display")

point() {  # point FILE INDEX -> "x y"
  python3 -c 'import json,sys; p=json.load(open(sys.argv[1]))["landmarks"][int(sys.argv[2])]; print(p[0], p[1])' "$1" "$2"
}
running() { kill -0 "$app_pid" 2>/dev/null; }
stopped() { ! running; }

"$GUISECTL" annotate "$IMG" >"$LOG" 2>&1 &
app_pid=$!
wait_for 60 grep -q "window open" "$LOG" || { cat "$LOG"; echo "FAIL: no window"; exit 1; }
check "no face in a drawing: starts from the template" grep -q "no face found: mean face template" "$LOG"
wid=$(xdotool search --sync --onlyvisible --name "guise annotate - toon" | head -n1)
# A small avatar is shown at a whole zoom: 320x240 at 2, plus the 22 px status line.
check "the window shows the image at zoom 2" sh -c \
  "xdotool getwindowgeometry $wid | grep -q 'Geometry: 640x502'"
ZOOM=2

xdotool mousemove --window "$wid" 2 2
xdotool key s
wait_for 30 test -f "$PKG/avatar.json" || { cat "$LOG"; echo "FAIL: 's' saved nothing"; exit 1; }
cp "$PKG/avatar.json" "$T/first.json"
read -r x0 y0 < <(point "$T/first.json" 30)
# Image point p is at window position (p + 0.5) * zoom (docs/avatar.md): grab the nose
# tip, drag it by (23, 17) screen pixels in two motions, release, save: it moves by
# (23, 17) / zoom image pixels.
sx=$(python3 -c "print(round(($x0 + 0.5) * $ZOOM))") sy=$(python3 -c "print(round(($y0 + 0.5) * $ZOOM))")
xdotool mousemove --window "$wid" "$sx" "$sy" mousedown 1 \
  mousemove --window "$wid" $((sx + 10)) $((sy + 8)) \
  mousemove --window "$wid" $((sx + 23)) $((sy + 17)) mouseup 1
xdotool key s
wait_for 30 sh -c "! cmp -s '$PKG/avatar.json' '$T/first.json'" || { cat "$LOG"; echo "FAIL: second save"; }
read -r x1 y1 < <(point "$PKG/avatar.json" 30)
check "point 30 moved by the drag (23, 17) / $ZOOM: ($x0, $y0) -> ($x1, $y1)" python3 -c \
  "import sys; sys.exit(0 if abs($x1 - $x0 - 23 / $ZOOM) < 0.01 and abs($y1 - $y0 - 17 / $ZOOM) < 0.01 else 1)"
check "the other 67 points did not move" python3 -c '
import json, sys
a = json.load(open(sys.argv[1]))["landmarks"]; b = json.load(open(sys.argv[2]))["landmarks"]
sys.exit(0 if all(a[i] == b[i] for i in range(68) if i != 30) else 1)' "$T/first.json" "$PKG/avatar.json"
check "the package holds the image" test -f "$PKG/image.png"
check "the second save replaced its own package (no --force needed)" test "$(grep -c "saved $PKG" "$LOG")" = 2

# An unsaved change: the first q refuses, the second quits without saving.
cp "$PKG/avatar.json" "$T/second.json"
read -r ex ey < <(point "$T/second.json" 8)
ex=$(python3 -c "print(round(($ex + 0.5) * $ZOOM))") ey=$(python3 -c "print(round(($ey + 0.5) * $ZOOM))")
xdotool mousemove --window "$wid" "$ex" "$ey" mousedown 1 mousemove --window "$wid" "$ex" $((ey - 9)) mouseup 1
xdotool key q
wait_for 30 grep -q "unsaved changes: press q again" "$LOG"
check "q with unsaved changes asks first" running
xdotool key q
wait_for 30 stopped
wait "$app_pid"; rc=$?; app_pid=
check "the second q quits with status 0 (got $rc)" test "$rc" = 0
check "quitting without saving left the package as saved" cmp -s "$PKG/avatar.json" "$T/second.json"

# Another image of the same name would replace the package: refused before the window opens.
out=$("$GUISECTL" annotate "$IMG" 2>&1); rc=$?
check "an existing package is not replaced without --force (status $rc)" test "$rc" = 64
check "... and says so" grep -q "already exists; pass --force" <<<"$out"
check "... and how to edit it" grep -q "guisectl annotate $PKG" <<<"$out"

# Editing it by name opens the package; q quits at once without changes.
LOG2=$T/edit.log  # a fresh file: the redirection of a background job happens later
"$GUISECTL" annotate toon >"$LOG2" 2>&1 &
app_pid=$!
wait_for 60 grep -q "window open" "$LOG2" || { cat "$LOG2"; echo "FAIL: no window for the package"; exit 1; }
check "a user avatar's name opens its package" grep -q "editing $PKG" "$LOG2"
wid=$(xdotool search --sync --onlyvisible --name "guise annotate - toon" | head -n1)
xdotool mousemove --window "$wid" 2 2 key q
wait_for 30 stopped
wait "$app_pid"; rc=$?; app_pid=
check "q without changes quits at once (status $rc)" test "$rc" = 0
check "the package was not touched" cmp -s "$PKG/avatar.json" "$T/second.json"

# An expression keyframe: --keyframe joy starts on it (a new one: the neutral points); the
# mouth corner dragged and saved goes into keyframes/joy only.
out=$("$GUISECTL" annotate toon --keyframe "big smile" 2>&1); rc=$?
check "--keyframe with a name that is not one: status 64 (got $rc)" test "$rc" = 64
check "... and says which rule" grep -q "'big smile' is not a keyframe name" <<<"$out"
LOG3=$T/keyframe.log
"$GUISECTL" annotate toon --keyframe joy >"$LOG3" 2>&1 &
app_pid=$!
wait_for 60 grep -q "window open" "$LOG3" || { cat "$LOG3"; echo "FAIL: no window for --keyframe"; exit 1; }
check "--keyframe joy says it starts as the neutral points" grep -q "editing keyframe 'joy' (new" "$LOG3"
wid=$(xdotool search --sync --onlyvisible --name "guise annotate - toon" | head -n1)
read -r mx my < <(point "$T/second.json" 48)
mx=$(python3 -c "print(round(($mx + 0.5) * $ZOOM))") my=$(python3 -c "print(round(($my + 0.5) * $ZOOM))")
xdotool mousemove --window "$wid" "$mx" "$my" mousedown 1 \
  mousemove --window "$wid" $((mx - 4)) $((my - 6)) \
  mousemove --window "$wid" $((mx - 8)) $((my - 12)) mouseup 1
xdotool key s
wait_for 30 sh -c "! cmp -s '$PKG/avatar.json' '$T/second.json'" || { cat "$LOG3"; echo "FAIL: keyframe save"; }
xdotool key q
wait_for 30 stopped
wait "$app_pid"; rc=$?; app_pid=
check "q after saving the keyframe quits (status $rc)" test "$rc" = 0
check "the keyframe joy: point 48 moved by (-8, -12) / $ZOOM, the rest as the neutral" python3 -c '
import json, sys
j = json.load(open(sys.argv[1])); n = json.load(open(sys.argv[2]))["landmarks"]
k = j["keyframes"]["joy"]
ok = abs(k[48][0] - n[48][0] + 4) < 0.01 and abs(k[48][1] - n[48][1] + 6) < 0.01
ok = ok and all(k[i] == n[i] for i in range(68) if i != 48)
sys.exit(0 if ok and j["landmarks"] == n and list(j["keyframes"]) == ["joy"] else 1)' \
  "$PKG/avatar.json" "$T/second.json"
finish
