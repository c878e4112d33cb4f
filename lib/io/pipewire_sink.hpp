#pragma once

#include <memory>
#include <string>

#include "core/result.hpp"
#include "io/sink.hpp"
#include "io/spec.hpp"

namespace guise::io {

/// \brief True when guise was built with libpipewire-0.3 (the `pipewire` sink exists).
bool pipewire_supported();

/// \brief True when a PipeWire server accepts connections now ($PIPEWIRE_REMOTE, else
/// $XDG_RUNTIME_DIR/pipewire-0): a non-blocking connect(2) on its socket, no libpipewire
/// context. False when guise was built without libpipewire.
bool pipewire_server_reachable();

/// \brief Where the `pipewire` sink looks for its server, for messages.
std::string pipewire_socket_path();

/// \brief The node names of a `pipewire:NAME` spec: what apps show (node.description, NAME
/// as given, "guise" when empty or set with ?description=) and the node's identifier
/// (node.name: NAME in lower case with anything but letters, digits, '-', '_' and '.'
/// replaced by '-', or ?node=). Pure.
struct PipewireNames {
  std::string node_name;
  std::string description;
};
Result<PipewireNames> pipewire_names(const Spec& spec);

/// \brief A PipeWire camera: a `Video/Source` node with `media.role = Camera` that the
/// camera portal, Firefox, Chromium, GStreamer and Flatpak apps list.
///
/// The node is a driving pw_stream (PW_DIRECTION_OUTPUT) on its own pw_thread_loop. It
/// offers YUY2, I420 and NV12 at the output size and rate (the configured pixel format
/// first); the consumer picks one. write() converts the frame once, straight into a buffer
/// dequeued from the stream (MemFd, mapped), stamps spa_meta_header (pts, sequence: one
/// per output tick, so a consumer counts what it lost from the gaps), queues it and
/// triggers the graph. It never waits: with no consumer it returns at once, and with no
/// free buffer (a slow consumer) it counts a drop and returns.
///
/// No server at open, or the server went away: one log line, a new connection is tried
/// every second from the loop thread (the node is back within a second or two of a
/// restart); the other sinks never notice. Opening never fails for want of a server.
Result<std::unique_ptr<Sink>> open_pipewire_sink(const Spec& spec, const OutputFormat& format);

}  // namespace guise::io
