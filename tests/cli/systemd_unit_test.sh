#!/usr/bin/env bash
# systemd/guised.service passes `systemd-analyze --user verify` without a single complaint,
# and the check itself is shown to catch broken units (typo'd key, bad value, missing
# binary), so it cannot pass vacuously. Exit 0 pass, 1 fail, 77 skip.
set -u

src=${GUISE_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
build=${GUISE_BUILD_DIR:-$src/build}
unit=$src/systemd/guised.service

if ! command -v systemd-analyze >/dev/null; then
  echo "SKIP: systemd-analyze not installed (Debian package systemd)"
  exit 77
fi
[[ -f $unit ]] || { echo "FAIL: $unit is missing"; exit 1; }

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

# make_unit NAME SED-EXPR: a copy of the unit as $tmp/NAME/guised.service, edited by SED-EXPR.
make_unit() {
  mkdir -p "$tmp/$1"
  sed -e "s|^ExecStart=/usr/bin/guised|ExecStart=$exe|" -e "$2" "$unit" >"$tmp/$1/guised.service"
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

# What the daemon relies on, and what must never creep in.
expect() { grep -Eq "^$1\$" "$unit" || fail "guised.service lacks $1"; }
expect 'Type=notify'
expect 'ExecStart=/usr/bin/guised'
expect 'ExecReload=/bin/kill -HUP \$MAINPID'
expect 'WatchdogSec=10s'
expect 'Restart=on-failure'
expect 'NoNewPrivileges=yes'
expect 'WantedBy=default.target'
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
echo "PASS: guised.service verified ($exe)"
