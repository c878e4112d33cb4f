#!/usr/bin/env bash
# sd_notify: guised tells a notify socket READY=1 once frames flow, sends WATCHDOG=1 and
# STATUS= from the frame path while it runs, RELOADING=1 on SIGHUP, and STOPPING=1 on
# SIGTERM — the protocol a Type=notify unit with WatchdogSec relies on. The socket is a
# real AF_UNIX datagram socket, read by python3.
. "$(dirname "$0")/lib.sh"

python3 - "$T/notify.sock" "$T/messages" <<'PY' &
import socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind(sys.argv[1])
s.settimeout(60)
with open(sys.argv[2], "w") as out:
    while True:
        try:
            msg = s.recv(4096).decode()
        except socket.timeout:
            break
        out.write(msg.replace("\n", "|") + "\n")
        out.flush()
        if "STOPPING=1" in msg:
            break
PY
listener=$!
wait_for 10 test -S "$T/notify.sock"
env -u WATCHDOG_PID NOTIFY_SOCKET=$T/notify.sock WATCHDOG_USEC=400000 \
  "$GUISED" --source "replay:$CLIP?loop=1" --sink "y4m:$T/out.y4m" --size 64x48 2>"$T/log" &
pid=$!
check "READY=1 is sent" wait_for 20 grep -q "READY=1" "$T/messages"
check "STATUS= describes the state" wait_for 20 grep -q "STATUS=mask | camera ok" "$T/messages"
check "WATCHDOG=1 pings at least twice" wait_for 20 sh -c "[ \$(grep -c 'WATCHDOG=1' '$T/messages') -ge 2 ]"
kill -HUP $pid
check "SIGHUP: RELOADING=1" wait_for 10 grep -q "RELOADING=1" "$T/messages"
kill -TERM $pid
wait $pid
check "exit 0" test $? = 0
wait $listener
check "SIGTERM: STOPPING=1" grep -q "STOPPING=1" "$T/messages"
finish
