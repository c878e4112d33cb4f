#!/usr/bin/env bash
# A camera that stalls for 1.5 s: the output keeps its rate (within 2%), the last avatar
# frame is repeated, the stall is reported, and the output resumes afterwards.
. "$(dirname "$0")/lib.sh"

stall_at=20
"$GUISED" --source "replay:$CLIP?stall_at=$stall_at&stall_for=1500" --sink "y4m:$T/out.y4m" \
  --size 320x240 --frames 120 --stats "$T/stats.json" 2>"$T/log"
check "guised exits 0" test $? = 0
fps=$(json "$T/stats.json" output_fps)
check "output rate $fps within 2% of 30" python3 -c "import sys; sys.exit(abs($fps - 30) / 30 > 0.02)"
check "120 frames written" test "$(probe "$T/out.y4m" | cut -d, -f5)" = 120
repeated=$(json "$T/stats.json" repeated)
check "frames repeated during the stall ($repeated >= 30)" test "$repeated" -ge 30
check "one stall counted" test "$(json "$T/stats.json" stalls)" = 1
check "the stall is logged" grep -q "camera: no frame for 1.0 s (stalled); showing the neutral avatar" "$T/log"
check "frames flow again after it" grep -q "camera: receiving frames" "$T/log"
# More frames processed than the camera gave before the stall: some came after it. (How
# many depends on the machine: under ThreadSanitizer, beside a build, 40 in all.)
processed=$(json "$T/stats.json" frames_processed)
check "processing resumed ($processed frames processed > the $stall_at before the stall)" \
  test "$processed" -gt "$stall_at"
finish
