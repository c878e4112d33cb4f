#include "ipc/client.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>

#include "core/clock.hpp"
#include "ipc/protocol.hpp"

namespace guise::ipc {

Result<Client> Client::connect(const std::filesystem::path& path, std::chrono::milliseconds timeout) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const std::string s = path.string();
  if (s.size() >= sizeof(addr.sun_path)) return make_error(Errc::kInvalidArgument, s + ": path too long");
  std::memcpy(addr.sun_path, s.c_str(), s.size() + 1);
  Client c;
  c.fd_.reset(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (::connect(c.fd_.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    const int err = errno;
    return make_error(err == ENOENT || err == ECONNREFUSED ? Errc::kNotFound : Errc::kIo,
                      fmt::format("cannot connect to guised at {}: {}", s, std::strerror(err)));
  }
  auto greeting = c.read_json(timeout);
  if (!greeting) return greeting.error();
  if (greeting->contains("error")) {
    return make_error(Errc::kBusy, fmt::format("guised refused the connection: {}",
                                               (*greeting)["error"].value("message", "")));
  }
  if (greeting->value("protocol", 0) != kProtocolVersion) {
    return make_error(Errc::kUnsupported,
                      fmt::format("guised at {} speaks protocol {}, this client {}", s,
                                  greeting->value("protocol", 0), kProtocolVersion));
  }
  c.greeting_ = std::move(*greeting);
  return c;
}

Result<void> Client::send_raw(std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::send(fd_.get(), bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      return make_error(Errc::kIo, fmt::format("send to guised: {}", std::strerror(errno)));
    }
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return {};
}

Result<std::string> Client::read_line(std::chrono::milliseconds timeout) {
  const TimestampNs deadline = monotonic_now_ns() + std::chrono::nanoseconds(timeout).count();
  for (;;) {
    const auto nl = buffer_.find('\n');
    if (nl != std::string::npos) {
      std::string line = buffer_.substr(0, nl);
      buffer_.erase(0, nl + 1);
      return line;
    }
    const TimestampNs left = deadline - monotonic_now_ns();
    if (left <= 0) return make_error(Errc::kTimeout, "guised did not answer in time");
    pollfd p{fd_.get(), POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(left / 1'000'000) + 1);
    if (r < 0) {
      if (errno == EINTR) continue;
      // Retrying a failing poll() would spin until the deadline.
      return make_error(Errc::kIo, fmt::format("poll on the guised socket: {}", std::strerror(errno)));
    }
    if (r == 0) continue;
    char buf[8192];
    const ssize_t n = ::recv(fd_.get(), buf, sizeof(buf), 0);
    if (n == 0) return make_error(Errc::kDeviceLost, "guised closed the connection");
    if (n < 0) {
      if (errno == EINTR || errno == EAGAIN) continue;
      return make_error(Errc::kIo, fmt::format("read from guised: {}", std::strerror(errno)));
    }
    buffer_.append(buf, static_cast<std::size_t>(n));
  }
}

Result<nlohmann::json> Client::read_json(std::chrono::milliseconds timeout) {
  auto line = read_line(timeout);
  if (!line) return line.error();
  auto j = nlohmann::json::parse(*line, nullptr, false);
  if (j.is_discarded()) return make_error(Errc::kCorrupt, "guised sent a line that is not JSON");
  return j;
}

Result<Reply> Client::call(const std::string& cmd, const std::vector<std::string>& args,
                           std::chrono::milliseconds timeout, const ProgressFn& on_progress) {
  const std::int64_t id = next_id_++;
  nlohmann::json req = {{"id", id}, {"cmd", cmd}};
  if (!args.empty()) req["args"] = args;
  if (auto r = send_raw(req.dump() + "\n"); !r) return r.error();
  const TimestampNs span = std::chrono::nanoseconds(timeout).count();
  TimestampNs deadline = monotonic_now_ns() + span;
  for (;;) {
    const auto left = std::chrono::nanoseconds(std::max<TimestampNs>(0, deadline - monotonic_now_ns()));
    auto j = read_json(std::chrono::duration_cast<std::chrono::milliseconds>(left));
    if (!j) return j.error();
    if (j->contains("event")) {
      const auto& data = (*j)["data"];
      if ((*j)["event"] == "progress" && data.is_object() && data.value("id", nlohmann::json()) == id) {
        deadline = monotonic_now_ns() + span;
        if (on_progress) on_progress(data);
        continue;
      }
      events_.push_back(std::move(*j));
      continue;
    }
    if (!j->contains("id") || (*j)["id"] != id) continue;
    Reply reply;
    reply.ok = j->value("ok", false);
    if (reply.ok) {
      reply.result = (*j)["result"];
    } else {
      reply.error_code = (*j)["error"].value("code", "failed");
      reply.error_message = (*j)["error"].value("message", "");
    }
    return reply;
  }
}

Result<nlohmann::json> Client::next_event(std::chrono::milliseconds timeout) {
  if (!events_.empty()) {
    nlohmann::json e = std::move(events_.front());
    events_.erase(events_.begin());
    return e;
  }
  const TimestampNs deadline = monotonic_now_ns() + std::chrono::nanoseconds(timeout).count();
  for (;;) {
    const auto left = std::chrono::nanoseconds(std::max<TimestampNs>(0, deadline - monotonic_now_ns()));
    auto j = read_json(std::chrono::duration_cast<std::chrono::milliseconds>(left));
    if (!j) return j.error();
    if (j->contains("event")) return j;
  }
}

}  // namespace guise::ipc
