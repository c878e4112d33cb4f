#!/usr/bin/env bash
# A running daemon: live values are validated by the config schema (the range, the one
# strict number parser), unavailable commands are refused rather than ignored, a config
# replaced by a fifo is refused on reload without hanging, request ids are never wrapped,
# and a --stats file that cannot be written at exit makes the exit status non-zero.
. "$(dirname "$0")/lib.sh"
SOCK=$XDG_RUNTIME_DIR/guise/control.sock
CONF=$T/guise.toml
printf '[tracking]\nsmoothing = 1.5\n' >"$CONF"
mkdir "$T/stats"
"$GUISED" --config "$CONF" --source "replay:$CLIP?loop=1" --sink "y4m:$T/out.y4m" --size 64x48 \
  --stats "$T/stats/stats.json" 2>>"$T/daemon.log" &
pid=$!
wait_for 30 "$GUISECTL" status >/dev/null 2>&1
check "the daemon answers" "$GUISECTL" status --json >/dev/null

expect_refused() {  # expect_refused DESCRIPTION PATTERN KEY VALUE: exit 1, the message, no change
  local what=$1 pattern=$2 key=$3 value=$4 before
  before=$("$GUISECTL" get "$key")
  "$GUISECTL" set "$key" "$value" 2>"$T/err"
  local rc=$?
  if [ $rc = 1 ] && grep -q -- "$pattern" "$T/err" && [ "$("$GUISECTL" get "$key")" = "$before" ]; then
    ok "$what"
  else
    bad "$what (exit $rc, now $("$GUISECTL" get "$key")): $(cat "$T/err")"
  fi
}
# Was answered ok (and `get` returned it) while the pipeline refused it in the log.
expect_refused "set smoothing 1e308: refused with the config file's range" \
  "smoothing: 1e+308 is out of range: expected a number greater than 0 and at most 1000" smoothing 1e308
expect_refused "set smoothing_beta 5000: refused" "at most 1000\|from 0 to 1000" smoothing_beta 5000
check "get smoothing still gives the file's value" test "$("$GUISECTL" get smoothing)" = 1.5
# One strict number parser: " 0.5" was accepted (strtod skips leading space), "0.5 " not.
expect_refused "set alpha ' 0.5': a leading space is refused" "alpha: ' 0.5' is not a number" alpha " 0.5"
expect_refused "set alpha '0.5 ': a trailing space is refused" "alpha: '0.5 ' is not a number" alpha "0.5 "
expect_refused "set alpha 1e999 is refused" "outside the range of a number" alpha 1e999
expect_refused "set alpha nan is refused" "not a finite number" alpha nan
expect_refused "set alpha inf is refused" "not a finite number" alpha inf
"$GUISECTL" set alpha 0.5 >/dev/null
check "set alpha 0.5 is taken" test "$("$GUISECTL" get alpha)" = 0.5
expect_refused "set log_level bogus is refused" '"bogus" is not one of trace' log_level bogus
# Was reported as "not found".
expect_refused "set background /dev/zero: not a regular image file" \
  '"/dev/zero" is a character device, not a regular image file' background /dev/zero

# The protocol: calibrate's arguments are checked at once; ids stay exact.
timeout $((10 * WAIT_SCALE)) python3 - "$SOCK" >"$T/replies" <<'EOF'
import json, socket, sys
s = socket.socket(socket.AF_UNIX)
s.connect(sys.argv[1])
f = s.makefile("rwb")
f.readline()
for req in ['{"id":1,"cmd":"calibrate","args":["--expressions","../x"]}',
            '{"id":2,"cmd":"calibrate","args":["--bogus"]}',
            '{"id":18446744073709551615,"cmd":"ping"}',
            '{"id":9223372036854775807,"cmd":"ping"}']:
    f.write(req.encode() + b"\n")
    f.flush()
    print(f.readline().decode().strip())
EOF
check "calibrate --expressions ../x: refused at once, naming the bad name" \
  sh -c "sed -n 1p '$T/replies' | grep -q '\"code\":\"invalid-value\",\"message\":\"calibrate --expressions: .../x. is not an expression name'"
check "calibrate --bogus: refused" \
  sh -c "sed -n 2p '$T/replies' | grep -q '\"code\":\"invalid-value\",\"message\":\"calibrate: unknown argument'"
check "id 2^64-1 is refused, not echoed as -1" \
  sh -c "sed -n 3p '$T/replies' | grep -q 'bad-request' && ! grep -q '\"id\":-1' '$T/replies'"
check "id 2^63-1 is echoed exactly" sh -c "sed -n 4p '$T/replies' | grep -q '\"id\":9223372036854775807,\"ok\":true'"
"$GUISECTL" calibrate >/dev/null
check "calibrate without arguments still works" test $? = 0

# The config replaced by a fifo: reload is refused with the path, at once.
rm "$CONF" && mkfifo "$CONF"
timeout $((20 * WAIT_SCALE)) "$GUISECTL" reload 2>"$T/err"
rc=$?
check "reload of a fifo config fails at once (exit $rc)" test $rc = 1
check "reload of a fifo config names it" grep -q "$CONF is a fifo, not a regular file" "$T/err"
check "the daemon still answers after that" "$GUISECTL" status --json >/dev/null
kill -HUP $pid
check "SIGHUP with the fifo is refused too" wait_for 10 grep -q "reload failed, keeping the running config: $CONF is a fifo" "$T/daemon.log"
rm "$CONF" && printf '[tracking]\nsmoothing = 2\n' >"$CONF"
"$GUISECTL" reload >/dev/null
check "a regular file again reloads" test "$("$GUISECTL" get smoothing)" = 2

# --stats was checked at start; a folder that vanished since makes the exit non-zero.
rm -rf "$T/stats"
kill -TERM $pid
wait_for 30 sh -c "! kill -0 $pid 2>/dev/null"
check "SIGTERM stops the daemon after all that" sh -c "! kill -0 $pid 2>/dev/null"
kill -KILL $pid 2>/dev/null  # only if it did not stop: the check above has failed then
wait $pid
rc=$?
check "a --stats file that cannot be written at exit: exit 74 (was 0)" test $rc = 74
check "... and the message names it" grep -q -- "--stats $T/stats/stats.json: cannot write the file" "$T/daemon.log"
check "the y4m output is still published" test -s "$T/out.y4m"
finish
