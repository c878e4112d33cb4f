#!/usr/bin/env bash
# The privacy invariant, checked structurally (docs/design.md): only lib/render may write
# rendered-frame pixels (RenderAccess grants the key), sinks take RenderedFrame only, and
# no code mentions a way to pass the camera image through.
. "$(dirname "$0")/lib.sh"
cd "$GUISE_SOURCE_DIR" || exit 1

writers=$(grep -rl "RenderAccess::key()" lib daemon tools | grep -v '^lib/render/' || true)
check "RenderAccess is used only in lib/render (others: ${writers:-none})" test -z "$writers"
check "Sink::write takes a RenderedFrame" grep -q "virtual Result<void> write(const RenderedFrame& frame) = 0;" lib/io/sink.hpp
sinkwrites=$(grep -rhoE "write\(const [A-Za-z]+Frame&" lib/io | sort -u)
check "every sink write() takes RenderedFrame ($sinkwrites)" test "$sinkwrites" = "write(const RenderedFrame&"
leaks=$(grep -rniE "passthrough|pass-through" lib daemon tools | grep -viE "never|no pass|not pass" || true)
check "no passthrough anywhere (${leaks:-none})" test -z "$leaks"
finish
