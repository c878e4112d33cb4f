#!/usr/bin/env bash
# systemd/guised.service and systemd/guised.socket pass `systemd-analyze --user verify`
# without a single complaint, and the check itself is shown to catch broken units (typo'd
# key, bad value, missing binary, a socket naming no service), so it cannot pass vacuously.
# Exit 0 pass, 1 fail, 77 skip.
set -u

src=${GUISE_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
build=${GUISE_BUILD_DIR:-$src/build}
unit=$src/systemd/guised.service
socket_unit=$src/systemd/guised.socket

if ! command -v systemd-analyze >/dev/null; then
  echo "SKIP: systemd-analyze not installed (Debian package systemd)"
  exit 77
fi
[[ -f $unit ]] || { echo "FAIL: $unit is missing"; exit 1; }
[[ -f $socket_unit ]] || { echo "FAIL: $socket_unit is missing"; exit 1; }

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# verify --user needs an existing 0700 runtime dir (docs/NOTES: "Failed to lookup
# RuntimeDirectory path" otherwise).
install -d -m 0700 "$tmp/runtime"

# verify checks that ExecStart's binary exists: use the built daemon when there is one.
exe=$build/daemon/guised
if [[ ! -x $exe ]]; then
  exe=$tmp/guised
  printf '#!/bin/sh\nexit 0\n' >"$exe"
  chmod +x "$exe"
fi

failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# make_unit NAME SED-EXPR [SOCKET-SED-EXPR]: copies of both units in $tmp/NAME/, the service
# edited by SED-EXPR, the socket by SOCKET-SED-EXPR; prints the service's path. They share
# a folder because verify looks for the service a socket names next to the socket.
make_unit() {
  mkdir -p "$tmp/$1"
  sed -e "s|^ExecStart=/usr/bin/guised|ExecStart=$exe|" -e "$2" "$unit" >"$tmp/$1/guised.service"
  sed -e "${3:-}" "$socket_unit" >"$tmp/$1/guised.socket"
  echo "$tmp/$1/guised.service"
}

# verify FILE: 0 when systemd accepts FILE without any message about it.
# Unknown keys and unparsable values are only warnings with exit status 0, so the output
# counts too. Man pages are not installed in a build tree: --man=no.
verify() {
  local out rc
  out=$(XDG_RUNTIME_DIR=$tmp/runtime systemd-analyze --user --man=no verify "$1" 2>&1)
  rc=$?
  [[ -n $out ]] && printf '%s\n' "$out" | sed 's/^/  | /'
  [[ $rc -eq 0 ]] && ! grep -q 'guised' <<<"$out"
}

good=$(make_unit good '')
grep -q "^ExecStart=$exe\$" "$good" || fail "ExecStart was not rewritten in the copy"
echo "verify: the unit as shipped"
verify "$good" || fail "systemd-analyze verify complains about systemd/guised.service"

echo "verify: a typo'd key (must be reported)"
verify "$(make_unit typo 's/^WatchdogSec=/WatchdogSecc=/')" &&
  fail "a typo'd key went unnoticed: the check is vacuous"
echo "verify: a bad value (must be reported)"
verify "$(make_unit badvalue 's/^Type=notify$/Type=notifyy/')" &&
  fail "Type=notifyy went unnoticed: the check is vacuous"
echo "verify: a missing binary (must be reported)"
verify "$(make_unit nobinary "s|^ExecStart=.*|ExecStart=$tmp/does-not-exist|")" &&
  fail "a missing ExecStart binary went unnoticed"

echo "verify: the socket unit as shipped"
verify "$tmp/good/guised.socket" || fail "systemd-analyze verify complains about systemd/guised.socket"
echo "verify: a typo'd socket key (must be reported)"
make_unit socktypo '' 's/^Accept=no$/Acept=no/' >/dev/null
verify "$tmp/socktypo/guised.socket" && fail "a typo'd key in guised.socket went unnoticed: the check is vacuous"
echo "verify: a bad socket value (must be reported)"
make_unit sockvalue '' 's/^SocketMode=0600$/SocketMode=0x9/' >/dev/null
verify "$tmp/sockvalue/guised.socket" && fail "SocketMode=0x9 went unnoticed: the check is vacuous"
echo "verify: a socket naming a service that does not exist (must be reported)"
make_unit socknoservice '' 's/^Service=guised.service$/Service=guisedd.service/' >/dev/null
verify "$tmp/socknoservice/guised.socket" && fail "Service=guisedd.service went unnoticed"

# What the daemon relies on, and what must never creep in.
expect() { grep -Eq "^$1\$" "$unit" || fail "guised.service lacks $1"; }
expect 'Type=notify'
expect 'ExecStart=/usr/bin/guised'
expect 'ExecReload=/bin/kill -HUP \$MAINPID'
expect 'WatchdogSec=10s'
expect 'Restart=on-failure'
expect 'NoNewPrivileges=yes'
expect 'WantedBy=default.target'
# After PipeWire when there is one (the pipewire sink), never failing without it.
expect 'Wants=pipewire.service'
expect 'After=pipewire.service.*'
grep -Eq '^(Requires|BindsTo|Requisite)=.*pipewire' "$unit" &&
  fail "guised.service must not fail without PipeWire (Wants=, not Requires=)"
# guised.socket's file lives in the runtime directory: removing it at stop would unlink it.
expect 'RuntimeDirectory=guise'
expect 'RuntimeDirectoryPreserve=yes'
# The socket unit: the path guisectl uses by default, private, one daemon for all clients
# (guised refuses the connection Accept=yes would pass).
expect_socket() { grep -Eq "^$1\$" "$socket_unit" || fail "guised.socket lacks $1"; }
expect_socket 'ListenStream=%t/guise/control.sock'
expect_socket 'SocketMode=0600'
expect_socket 'DirectoryMode=0700'
expect_socket 'Accept=no'
expect_socket 'Service=guised.service'
expect_socket 'WantedBy=sockets.target'
[[ $(grep -c '^Listen' "$socket_unit") == 1 ]] || fail "guised.socket must have exactly one Listen*= line"
# llvmpipe (GLES without a GPU) JIT-compiles into W+X memory.
grep -Eq '^MemoryDenyWriteExecute=(yes|true|1|on)' "$unit" &&
  fail "MemoryDenyWriteExecute= would break the llvmpipe renderer"
# Mount-namespace options need unprivileged user namespaces in a user unit.
grep -Eq '^(ProtectSystem|ProtectHome|PrivateTmp|PrivateDevices)=' "$unit" &&
  fail "a file-system sandboxing option keeps guised from starting where user namespaces are off"

if ((failures > 0)); then
  echo "$failures check(s) failed"
  exit 1
fi
echo "PASS: guised.service and guised.socket verified ($exe)"
