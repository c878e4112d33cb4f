#!/usr/bin/env bash
# guised started by socket activation, as guised.socket does it. systemd-socket-activate
# (Debian package systemd) speaks the same LISTEN_FDS/LISTEN_PID protocol as systemd's
# socket units and needs no running systemd: it binds the socket, waits for the first
# connection, then execs the real guised (same pid) with the socket as fd 3. The real
# guisectl then talks to it; on a clean stop the socket file, which guised did not create,
# must still be there, untouched. Then what guised must refuse: two sockets, a datagram
# socket, a plain file as fd 3. Exit 0 pass, 1 fail, 77 skip.
if ! command -v systemd-socket-activate >/dev/null; then
  echo "SKIP: systemd-socket-activate not installed (Debian package systemd)"
  exit 77
fi
. "$(dirname "$0")/lib.sh"
SOCK=$XDG_RUNTIME_DIR/guise/control.sock
DAEMON_ARGS=(--source "replay:$CLIP?loop=1" --sink "y4m:$T/out.y4m" --size 320x240)
# As DirectoryMode=0700 in guised.socket.
mkdir -m 0700 "$XDG_RUNTIME_DIR/guise"

raw_ping() {  # raw_ping SOCKET: the protocol's ping, which guisectl has no command for
  timeout $((10 * WAIT_SCALE)) python3 -c '
import json, socket, sys
s = socket.socket(socket.AF_UNIX); s.connect(sys.argv[1])
f = s.makefile("rwb")
greeting = json.loads(f.readline())
f.write(b"{\"id\": 7, \"cmd\": \"ping\"}\n"); f.flush()
reply = json.loads(f.readline())
sys.exit(0 if greeting.get("protocol") and reply.get("id") == 7 and reply.get("ok") else 1)' "$1"
}
# trigger SOCKET: connect once, as a client would, so the activator starts the daemon.
trigger() { python3 -c 'import socket, sys; s = socket.socket(socket.AF_UNIX); s.connect(sys.argv[1])' "$1"; }

# --- the daemon on an inherited socket -------------------------------------------------
# The activator makes its socket 0644, a mode guised never gives its own (0600): a chmod
# would show. An explicit --socket is given too: the inherited socket must win.
# systemd-socket-activate passes on only the variables named with -E: a sanitizer run's
# options (tests/sanitize/run.sh) must reach guised too.
PASS_ENV=()
for v in ASAN_OPTIONS LSAN_OPTIONS UBSAN_OPTIONS TSAN_OPTIONS GUISE_MODEL_DIR; do
  [ -n "${!v:-}" ] && PASS_ENV+=(-E "$v")
done
systemd-socket-activate "${PASS_ENV[@]}" -l "$SOCK" "$GUISED" "${DAEMON_ARGS[@]}" --socket "$T/explicit.sock" \
  2>"$T/daemon.log" &
pid=$!
check "the activator binds the socket" wait_for 10 test -S "$SOCK"
check "... and waits for a client before it runs guised" grep -q '^systemd-socket' "/proc/$pid/comm"
before=$(stat -c '%i %a %u' "$SOCK")
check "guisectl status starts the daemon and gets an answer" \
  wait_for 60 sh -c "\"$GUISECTL\" status >'$T/status' 2>'$T/status.err'"
check "... the activator exec'd guised in place (same pid)" grep -q guised "/proc/$pid/comm"
check "status shows a running pipeline" grep -qi "avatar" "$T/status"
check "ping over the inherited socket" raw_ping "$SOCK"
"$GUISECTL" status --json >"$T/status.json"
check "status --json counts frames" wait_for 30 sh -c "\"$GUISECTL\" status --json | python3 -c \"import json, sys; assert json.load(sys.stdin)['frames_out'] > 0\""
check "the daemon logs that it serves the socket systemd passed" \
  grep -q "control: $SOCK (passed by systemd socket activation)" "$T/daemon.log"
check "... and that --socket lost to it" grep -q -- "--socket $T/explicit.sock is ignored" "$T/daemon.log"
check "... and did not bind the --socket path" test ! -e "$T/explicit.sock"
kill -TERM "$pid"
wait "$pid"
check "SIGTERM: exit 0 (got $?)" test $? = 0
check "the socket file is still there and still a socket" test -S "$SOCK"
after=$(stat -c '%i %a %u' "$SOCK" 2>/dev/null)
check "... the very file the activator made: inode, mode, owner unchanged ($before -> $after)" \
  test "$before" = "$after"
check "... not one guised would have made (0600)" test "${before#* }" != "600 $(id -u)"
check "the y4m was published" test -s "$T/out.y4m"

# --- what guised refuses -----------------------------------------------------------------
# expect_refusal NAME PID MESSAGE: the daemon exits 64 (EX_USAGE: a unit or usage error
# that a restart cannot fix, RestartPreventExitStatus=64) and says MESSAGE. Each refusal
# runs under `timeout`: a guised that wrongly keeps running shows as 124, not as a hang.
expect_refusal() {
  local name=$1 p=$2 message=$3 rc
  wait "$p"
  rc=$?
  check "$name: exit 64 (got $rc)" test "$rc" = 64
  if grep -qF -- "$message" "$T/$name.log"; then
    ok "$name: the message says what was passed"
  else
    bad "$name: the message says what was passed (expected: $message)"
    sed 's/^/  | /' "$T/$name.log"
  fi
  check "$name: the message says what guised.socket should say" grep -q "single ListenStream=" "$T/$name.log"
}

timeout $((60 * WAIT_SCALE)) systemd-socket-activate "${PASS_ENV[@]}" -l "$T/a.sock" -l "$T/b.sock" "$GUISED" "${DAEMON_ARGS[@]}" \
  2>"$T/two.log" &
p=$!
wait_for 10 test -S "$T/b.sock" && trigger "$T/a.sock"
expect_refusal two "$p" "passed 2 file descriptors (LISTEN_FDS=2: fd 3: an AF_UNIX SOCK_STREAM socket listening on $T/a.sock; fd 4: an AF_UNIX SOCK_STREAM socket listening on $T/b.sock)"

timeout $((60 * WAIT_SCALE)) systemd-socket-activate "${PASS_ENV[@]}" --datagram -l "$T/d.sock" "$GUISED" "${DAEMON_ARGS[@]}" \
  2>"$T/dgram.log" &
p=$!
wait_for 10 test -S "$T/d.sock" &&
  python3 -c 'import socket, sys; socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM).sendto(b"x", sys.argv[1])' "$T/d.sock"
expect_refusal dgram "$p" "passed fd 3 (LISTEN_FDS=1), which is an AF_UNIX SOCK_DGRAM socket"

echo "not a socket" >"$T/plain"
# exec keeps the pid, so LISTEN_PID=$$ names guised, as systemd would.
timeout $((60 * WAIT_SCALE)) bash -c 'export LISTEN_PID=$$ LISTEN_FDS=1; exec "$@" 3<"'"$T/plain"'"' _ "$GUISED" \
  "${DAEMON_ARGS[@]}" 2>"$T/file.log" &
expect_refusal file $! "passed fd 3 (LISTEN_FDS=1), which is a regular file ($T/plain)"
check "no refused daemon wrote output" test ! -e "$T/out.y4m.partial"
if [ "$failed" != 0 ]; then sed 's/^/  daemon.log | /' "$T/daemon.log"; fi
finish
