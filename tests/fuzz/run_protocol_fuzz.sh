#!/usr/bin/env bash
# Builds the protocol fuzzer with clang, libFuzzer, ASan and UBSan (leak checking on) and
# runs it for a bounded number of iterations from a seed corpus. Fails on any crash, leak
# or sanitizer report.
set -euo pipefail
src=${GUISE_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
out=${GUISE_BUILD_DIR:-$src/build}/fuzz
runs=${GUISE_FUZZ_RUNS:-200000}
mkdir -p "$out/corpus"
command -v clang++ >/dev/null || { echo "clang++ missing: run scripts/setup"; exit 1; }
clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
  -I"$src/lib" $(pkg-config --cflags fmt) "$src/tests/fuzz/protocol_fuzz.cpp" \
  "$src/lib/ipc/protocol.cpp" "$src/lib/core/error.cpp" $(pkg-config --libs fmt) \
  -o "$out/protocol_fuzz"
# Seeds: valid requests of every shape, so the fuzzer starts deep in the parser.
i=0
for seed in '{"id":1,"cmd":"status"}' '{"cmd":"avatar.use","args":["robot"]}' \
            '{"id":-9223372036854775808,"cmd":"set","args":["alpha","0.5"]}' \
            '{"cmd":"subscribe"}' '[1,2,{"a":null}]' '{"id":1.5}' '"\ud800"'; do
  printf '%s' "$seed" >"$out/corpus/seed$i"; i=$((i + 1))
done
ASAN_OPTIONS=detect_leaks=1 "$out/protocol_fuzz" -runs="$runs" -seed=1 -max_len=4096 \
  -timeout=10 "$out/corpus" 2>&1 | tail -n 5
