#include "io/pipewire_sink.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <span>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "io/fd.hpp"

#if GUISE_HAVE_PIPEWIRE
#include <pipewire/pipewire.h>
#include <spa/param/video/format-utils.h>
#include <spa/pod/builder.h>
#endif

namespace guise::io {

std::string pipewire_socket_path() {
  const char* remote = std::getenv("PIPEWIRE_REMOTE");
  std::string name = remote != nullptr && *remote != '\0' ? remote : "pipewire-0";
  if (name.front() == '/') return name;
  const char* dir = std::getenv("PIPEWIRE_RUNTIME_DIR");
  if (dir == nullptr || *dir == '\0') dir = std::getenv("XDG_RUNTIME_DIR");
  if (dir == nullptr || *dir == '\0') return "$XDG_RUNTIME_DIR/" + name + " (XDG_RUNTIME_DIR is unset)";
  return std::string(dir) + "/" + name;
}

bool pipewire_server_reachable() {
  if (!pipewire_supported()) return false;
  const std::string path = pipewire_socket_path();
  sockaddr_un addr{};
  if (path.front() != '/' || path.size() >= sizeof(addr.sun_path)) return false;
  UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (!fd) return false;
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  const int r = ::connect(fd.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
  return r == 0 || errno == EINPROGRESS || errno == EAGAIN;
}

Result<PipewireNames> pipewire_names(const Spec& spec) {
  for (const auto& [key, value] : spec.options) {
    if (key != "description" && key != "node") {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("sink '{}': unknown option '{}'; a pipewire sink takes "
                                    "?description=TEXT and ?node=NAME",
                                    spec.str(), key));
    }
  }
  PipewireNames names;
  auto description = spec.options.find("description");
  names.description = description != spec.options.end() ? description->second
                      : spec.target.empty()             ? "guise"
                                                        : spec.target;
  auto node = spec.options.find("node");
  std::string base = node != spec.options.end() ? node->second
                     : spec.target.empty()      ? "guise"
                                                : spec.target;
  for (char& c : base) {
    const auto u = static_cast<unsigned char>(c);
    c = std::isalnum(u) || c == '-' || c == '_' || c == '.' ? static_cast<char>(std::tolower(u))
                                                            : '-';
  }
  if (base.empty() || names.description.empty()) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("sink '{}': the node needs a name; write pipewire or "
                                  "pipewire:NAME",
                                  spec.str()));
  }
  names.node_name = base;
  return names;
}

#if GUISE_HAVE_PIPEWIRE

bool pipewire_supported() { return true; }

namespace {

constexpr std::uint64_t kRetryNs = 1'000'000'000;  // a new connection every second
constexpr std::uint64_t kSoonNs = 1'000'000;         // the first try after a lost server

const char* format_name(std::uint32_t f) {
  switch (f) {
    case SPA_VIDEO_FORMAT_YUY2: return "YUY2";
    case SPA_VIDEO_FORMAT_I420: return "I420";
    case SPA_VIDEO_FORMAT_NV12: return "NV12";
    default: return "?";
  }
}

enum class State : int { kConnecting, kNoServer, kPaused, kStreaming, kError };

const char* state_name(State s) {
  switch (s) {
    case State::kConnecting: return "connecting";
    case State::kNoServer: return "no server";
    case State::kPaused: return "no consumer";
    case State::kStreaming: return "streaming";
    case State::kError: return "error";
  }
  return "?";
}

class PipewireSink final : public Sink {
 public:
  PipewireSink(PipewireNames names, const OutputFormat& format)
      : names_(std::move(names)), format_(format) {}

  ~PipewireSink() override {
    if (auto r = close(); !r) spdlog::error("{}", r.error().message);
  }

  Result<void> start() {
    static std::once_flag once;
    std::call_once(once, [] { pw_init(nullptr, nullptr); });
    loop_ = pw_thread_loop_new("guise-pipewire", nullptr);
    if (loop_ == nullptr) {
      return make_error(Errc::kIo, fmt::format("{}: cannot create the PipeWire loop: {}",
                                               description(), std::strerror(errno)));
    }
    pw_thread_loop_lock(loop_);
    context_ = pw_context_new(pw_thread_loop_get_loop(loop_), nullptr, 0);
    if (context_ == nullptr) {
      const int err = errno;
      pw_thread_loop_unlock(loop_);
      return make_error(Errc::kIo, fmt::format("{}: cannot create a PipeWire context: {}",
                                               description(), std::strerror(err)));
    }
    timer_ = pw_loop_add_timer(pw_thread_loop_get_loop(loop_), &PipewireSink::on_timer, this);
    connect();
    pw_thread_loop_unlock(loop_);
    if (pw_thread_loop_start(loop_) < 0) {
      return make_error(Errc::kIo, fmt::format("{}: cannot start the PipeWire thread: {}",
                                               description(), std::strerror(errno)));
    }
    started_ = true;
    return {};
  }

  Result<void> close() override {
    if (closed_ || loop_ == nullptr) return {};
    closed_ = true;
    if (started_) pw_thread_loop_stop(loop_);
    disconnect();
    if (timer_ != nullptr) pw_loop_destroy_source(pw_thread_loop_get_loop(loop_), timer_);
    timer_ = nullptr;
    if (context_ != nullptr) pw_context_destroy(context_);
    context_ = nullptr;
    pw_thread_loop_destroy(loop_);
    loop_ = nullptr;
    return {};
  }

  std::string description() const override {
    return fmt::format("pipewire:{} (node '{}', {}x{} {} fps)", names_.description,
                       names_.node_name, format_.width, format_.height, format_.fps);
  }

  /// The short name log lines start with.
  std::string name() const { return "pipewire:" + names_.description; }

  SinkStatus status() const override {
    SinkStatus s;
    const State st = state_.load();
    s.state = state_name(st);
    s.consumers = st == State::kNoServer ? 0 : consumers_.load();
    s.delivered = delivered_.load();
    s.dropped = dropped_.load();
    const std::uint32_t f = spa_format_.load();
    if (f != 0 && st == State::kStreaming) {
      s.format = fmt::format("{} {}x{}", format_name(f), format_.width, format_.height);
    }
    return s;
  }

  Result<void> write(const RenderedFrame& frame) override {
    if (!frame) return make_error(Errc::kInternal, fmt::format("{}: empty frame", description()));
    const cv::Mat& bgr = frame.pixels();
    if (bgr.cols != format_.width || bgr.rows != format_.height || bgr.type() != CV_8UC3) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("{}: frame is {}x{} (type {}), the sink was opened for "
                                    "{}x{} BGR",
                                    description(), bgr.cols, bgr.rows, bgr.type(),
                                    format_.width, format_.height));
    }
    const std::uint64_t seq = sequence_++;  // one per tick: a consumer sees what it missed
    if (state_.load() != State::kStreaming) return {};
    // The format as negotiated now (the loop thread changes it under the lock), then the
    // conversion outside the lock, so the loop's own work never waits for it (~1.5 ms at
    // 1280x720); a frame converted for a format renegotiated meanwhile is dropped.
    pw_thread_loop_lock(loop_);
    const Negotiated want{spa_format_.load(), width_, height_, size_};
    pw_thread_loop_unlock(loop_);
    if (want.format == 0) return {};
    if (want.width != bgr.cols || want.height != bgr.rows) {
      dropped_.fetch_add(1);  // negotiated at another size than the sink's: nothing fits
      return {};
    }
    const std::uint8_t* bytes = ready_yuyv(frame, want);
    if (bytes == nullptr) {
      staging_.resize(want.size);
      convert(frame, want, std::span<std::uint8_t>(staging_.data(), want.size));
      bytes = staging_.data();
    }
    pw_thread_loop_lock(loop_);
    Result<void> r = fill(bytes, want, seq);
    pw_thread_loop_unlock(loop_);
    return r;
  }

 private:
  // What a frame is converted for: the stream's format when the conversion began.
  struct Negotiated {
    std::uint32_t format = 0;
    int width = 0, height = 0;
    std::uint32_t size = 0;
    bool operator==(const Negotiated&) const = default;
  };

  // The renderer's own YUYV of \p frame, when the stream takes YUY2 at its size.
  static const std::uint8_t* ready_yuyv(const RenderedFrame& frame, const Negotiated& n) {
    if (n.format != SPA_VIDEO_FORMAT_YUY2) return nullptr;
    const cv::Mat* y = frame.yuyv();
    if (y == nullptr || y->rows != n.height || y->cols != n.width || y->type() != CV_8UC2 ||
        !y->isContinuous() || y->total() * 2 != n.size) {
      return nullptr;
    }
    return y->data;
  }

  // --- the output thread, under the loop lock ---------------------------------------------

  Result<void> fill(const std::uint8_t* bytes, const Negotiated& converted, std::uint64_t seq) {
    if (stream_ == nullptr || state_.load() != State::kStreaming || spa_format_.load() == 0) {
      return {};
    }
    if (!(Negotiated{spa_format_.load(), width_, height_, size_} == converted)) {
      dropped_.fetch_add(1);  // renegotiated while the frame was converted
      return {};
    }
    pw_buffer* b = pw_stream_dequeue_buffer(stream_);
    if (b == nullptr) {  // the consumer holds every buffer: this frame is lost to it
      dropped_.fetch_add(1);
      return {};
    }
    spa_buffer* buf = b->buffer;
    spa_data& d = buf->datas[0];
    if (d.data == nullptr || d.maxsize < size_) {
      d.chunk->size = 0;
      pw_stream_queue_buffer(stream_, b);
      dropped_.fetch_add(1);
      if (!buffer_warned_) {
        spdlog::warn("{}: PipeWire gave a buffer of {} bytes ({}), {} are needed; frames are "
                     "not sent",
                     name(), d.maxsize, d.data == nullptr ? "not mapped" : "mapped",
                     size_);
      }
      buffer_warned_ = true;
      return {};
    }
    std::memcpy(d.data, bytes, size_);
    if (auto* h = static_cast<spa_meta_header*>(
            spa_buffer_find_meta_data(buf, SPA_META_Header, sizeof(spa_meta_header)))) {
      h->flags = 0;
      h->offset = 0;
      h->pts = monotonic_now_ns();
      h->dts_offset = 0;
      h->seq = seq;
    }
    d.chunk->offset = 0;
    d.chunk->stride = static_cast<std::int32_t>(stride_);
    d.chunk->size = size_;
    d.chunk->flags = 0;
    pw_stream_queue_buffer(stream_, b);
    if (pw_stream_is_driving(stream_)) pw_stream_trigger_process(stream_);
    delivered_.fetch_add(1);
    return {};
  }

  // The output thread, outside the lock: \p out is staging_, sized for \p n.
  void convert(const RenderedFrame& frame, const Negotiated& n, std::span<std::uint8_t> out) {
    const cv::Mat& bgr = frame.pixels();
    const std::size_t luma = static_cast<std::size_t>(n.width) * n.height;
    switch (n.format) {
      case SPA_VIDEO_FORMAT_YUY2:
        bgr_to_yuyv(bgr, out, scratch_);
        break;
      case SPA_VIDEO_FORMAT_I420:
        bgr_to_i420(bgr, out);
        break;
      case SPA_VIDEO_FORMAT_NV12: {
        // I420 into the buffer, then its two chroma planes interleaved in place.
        bgr_to_i420(bgr, out);
        const std::size_t quarter = luma / 4;
        chroma_.assign(out.begin() + static_cast<std::ptrdiff_t>(luma), out.end());
        std::uint8_t* uv = out.data() + luma;
        const std::uint8_t* u = chroma_.data();
        const std::uint8_t* v = chroma_.data() + quarter;
        for (std::size_t i = 0; i < quarter; ++i) {
          uv[2 * i] = u[i];
          uv[2 * i + 1] = v[i];
        }
        break;
      }
      default:
        break;
    }
  }

  // --- the loop thread (or start/close, with the loop stopped or locked) -------------------

  void connect() {
    state_.store(State::kConnecting);
    core_ = pw_context_connect(context_, nullptr, 0);
    if (core_ == nullptr) {
      const int err = errno;
      state_.store(State::kNoServer);
      if (!no_server_said_) {
        spdlog::warn("{}: no PipeWire server at {} ({}); the camera node appears when one "
                     "starts (tried every second); the other sinks go on",
                     name(), pipewire_socket_path(), std::strerror(err));
      }
      no_server_said_ = true;
      arm_timer(kRetryNs);
      return;
    }
    pw_core_add_listener(core_, &core_listener_, &kCoreEvents, this);
    registry_ = pw_core_get_registry(core_, PW_VERSION_REGISTRY, 0);
    pw_registry_add_listener(registry_, &registry_listener_, &kRegistryEvents, this);

    pw_properties* props = pw_properties_new(
        PW_KEY_MEDIA_CLASS, "Video/Source", PW_KEY_MEDIA_ROLE, "Camera", PW_KEY_MEDIA_TYPE,
        "Video", PW_KEY_MEDIA_CATEGORY, "Capture", PW_KEY_NODE_NAME, names_.node_name.c_str(),
        PW_KEY_NODE_DESCRIPTION, names_.description.c_str(), PW_KEY_NODE_NICK,
        names_.description.c_str(), PW_KEY_MEDIA_NAME, names_.description.c_str(),
        PW_KEY_APP_NAME, "guised", nullptr);
    stream_ = pw_stream_new(core_, names_.node_name.c_str(), props);
    if (stream_ == nullptr) {
      spdlog::error("{}: cannot create the PipeWire stream: {}", name(),
                    std::strerror(errno));
      schedule_reconnect(kRetryNs);
      return;
    }
    pw_stream_add_listener(stream_, &stream_listener_, &kStreamEvents, this);

    std::uint8_t pod[1024];
    spa_pod_builder b{};
    spa_pod_builder_init(&b, pod, sizeof(pod));
    std::vector<const spa_pod*> params = enum_formats(&b);
    const int r = pw_stream_connect(
        stream_, PW_DIRECTION_OUTPUT, PW_ID_ANY,
        static_cast<pw_stream_flags>(PW_STREAM_FLAG_DRIVER | PW_STREAM_FLAG_MAP_BUFFERS),
        params.data(), static_cast<std::uint32_t>(params.size()));
    if (r < 0) {
      spdlog::error("{}: pw_stream_connect failed: {}", name(), std::strerror(-r));
      schedule_reconnect(kRetryNs);
      return;
    }
    spdlog::info("{}: {} PipeWire at {}; publishing the camera node", name(),
                 no_server_said_ || lost_ ? "connected again to" : "connected to",
                 pipewire_socket_path());
    no_server_said_ = false;
    lost_ = false;
  }

  /// One EnumFormat per format, each fixed (libwebrtc, in Chromium and Firefox, reads the
  /// format with spa_pod_get_id and skips a choice): the configured one first, one size,
  /// one rate.
  std::vector<const spa_pod*> enum_formats(spa_pod_builder* b) const {
    const std::uint32_t preferred = format_.pixel_format == PixelFormat::kI420
                                        ? SPA_VIDEO_FORMAT_I420
                                        : SPA_VIDEO_FORMAT_YUY2;
    std::vector<std::uint32_t> order = {preferred};
    for (std::uint32_t f : {SPA_VIDEO_FORMAT_YUY2, SPA_VIDEO_FORMAT_I420, SPA_VIDEO_FORMAT_NV12}) {
      if (f != preferred) order.push_back(f);
    }
    std::vector<std::uint32_t> offsets;
    for (std::uint32_t f : order) {
      spa_pod_frame object{};
      offsets.push_back(b->state.offset);
      spa_pod_builder_push_object(b, &object, SPA_TYPE_OBJECT_Format, SPA_PARAM_EnumFormat);
      spa_pod_builder_prop(b, SPA_FORMAT_mediaType, 0);
      spa_pod_builder_id(b, SPA_MEDIA_TYPE_video);
      spa_pod_builder_prop(b, SPA_FORMAT_mediaSubtype, 0);
      spa_pod_builder_id(b, SPA_MEDIA_SUBTYPE_raw);
      spa_pod_builder_prop(b, SPA_FORMAT_VIDEO_format, 0);
      spa_pod_builder_id(b, f);
      spa_pod_builder_prop(b, SPA_FORMAT_VIDEO_size, 0);
      spa_pod_builder_rectangle(b, static_cast<std::uint32_t>(format_.width),
                                static_cast<std::uint32_t>(format_.height));
      spa_pod_builder_prop(b, SPA_FORMAT_VIDEO_framerate, 0);
      spa_pod_builder_fraction(b, static_cast<std::uint32_t>(format_.fps), 1);
      spa_pod_builder_pop(b, &object);
    }
    // Pointers once the builder is done writing (its buffer does not move: a fixed array).
    std::vector<const spa_pod*> pods;
    for (std::uint32_t o : offsets) {
      pods.push_back(static_cast<const spa_pod*>(
          spa_pod_builder_deref(b, o)));
    }
    return pods;
  }

  void disconnect() {
    if (stream_ != nullptr) {
      spa_hook_remove(&stream_listener_);
      pw_stream_destroy(stream_);
      stream_ = nullptr;
    }
    if (registry_ != nullptr) {
      spa_hook_remove(&registry_listener_);
      pw_proxy_destroy(reinterpret_cast<pw_proxy*>(registry_));
      registry_ = nullptr;
    }
    if (core_ != nullptr) {
      spa_hook_remove(&core_listener_);
      pw_core_disconnect(core_);
      core_ = nullptr;
    }
    links_.clear();
    node_id_ = SPA_ID_INVALID;
    consumers_.store(0);
    spa_format_.store(0);
  }

  void arm_timer(std::uint64_t ns) {
    timespec value{static_cast<time_t>(ns / 1'000'000'000),
                   static_cast<long>(ns % 1'000'000'000)};
    pw_loop_update_timer(pw_thread_loop_get_loop(loop_), timer_, &value, nullptr, false);
  }

  /// Tears down and connects again from the timer, never inside a PipeWire callback:
  /// after \p ns (a lost server: soon; a stream the server refused: a second, so a
  /// refusal that repeats costs one attempt a second, not a busy loop).
  void schedule_reconnect(std::uint64_t ns) {
    reconnect_ = true;
    arm_timer(ns);
  }

  static void on_timer(void* data, std::uint64_t) {
    auto* self = static_cast<PipewireSink*>(data);
    if (self->reconnect_ || self->core_ != nullptr) self->disconnect();
    self->reconnect_ = false;
    self->connect();
  }

  static void on_core_error(void* data, std::uint32_t id, int, int res, const char* message) {
    auto* self = static_cast<PipewireSink*>(data);
    if (id != PW_ID_CORE) return;
    spdlog::warn("{}: lost the PipeWire server ({}: {}); connecting again every second",
                 self->name(), message != nullptr ? message : "", std::strerror(-res));
    self->lost_ = true;
    self->state_.store(State::kNoServer);
    self->no_server_said_ = true;  // said here; the retries stay quiet
    self->schedule_reconnect(kSoonNs);
  }

  void count_consumers() {
    int n = 0;
    if (node_id_ != SPA_ID_INVALID) {
      for (const auto& [link, node] : links_) n += node == node_id_ ? 1 : 0;
    }
    consumers_.store(n);
  }

  static void on_global(void* data, std::uint32_t id, std::uint32_t, const char* type,
                        std::uint32_t, const spa_dict* props) {
    auto* self = static_cast<PipewireSink*>(data);
    if (std::strcmp(type, PW_TYPE_INTERFACE_Link) != 0 || props == nullptr) return;
    const char* out = spa_dict_lookup(props, PW_KEY_LINK_OUTPUT_NODE);
    if (out == nullptr) return;
    self->links_[id] = static_cast<std::uint32_t>(std::strtoul(out, nullptr, 10));
    self->count_consumers();
  }

  static void on_global_remove(void* data, std::uint32_t id) {
    auto* self = static_cast<PipewireSink*>(data);
    if (self->links_.erase(id) != 0) self->count_consumers();
  }

  static void on_state_changed(void* data, pw_stream_state old, pw_stream_state state,
                               const char* error) {
    auto* self = static_cast<PipewireSink*>(data);
    switch (state) {
      case PW_STREAM_STATE_PAUSED:
        if (self->node_id_ == SPA_ID_INVALID) {
          self->node_id_ = pw_stream_get_node_id(self->stream_);
          spdlog::info("{}: node id {} is there", self->name(), self->node_id_);
          self->count_consumers();
        }
        if (old == PW_STREAM_STATE_STREAMING) {
          spdlog::info("{}: the consumer stopped", self->name());
        }
        self->stream_error_said_ = false;
        self->state_.store(State::kPaused);
        break;
      case PW_STREAM_STATE_STREAMING:
        spdlog::info("{}: streaming {} to a consumer", self->name(),
                     format_name(self->spa_format_.load()));
        self->state_.store(State::kStreaming);
        break;
      case PW_STREAM_STATE_ERROR:
        if (!self->stream_error_said_) {  // once until the node is up again
          spdlog::error("{}: the PipeWire stream failed ({}); publishing it again every "
                        "second",
                        self->name(), error != nullptr ? error : "no reason given");
        }
        self->stream_error_said_ = true;
        self->state_.store(State::kError);
        self->schedule_reconnect(kRetryNs);
        break;
      case PW_STREAM_STATE_UNCONNECTED:
      case PW_STREAM_STATE_CONNECTING:
        break;
    }
  }

  static void on_param_changed(void* data, std::uint32_t id, const spa_pod* param) {
    auto* self = static_cast<PipewireSink*>(data);
    if (id != SPA_PARAM_Format) return;
    if (param == nullptr) {
      self->spa_format_.store(0);
      return;
    }
    spa_video_info_raw info{};
    if (spa_format_video_raw_parse(param, &info) < 0) return;
    const int w = static_cast<int>(info.size.width), h = static_cast<int>(info.size.height);
    if (w != self->format_.width || h != self->format_.height) {
      spdlog::warn("{}: the consumer asked for {}x{}; only {}x{} is offered", self->name(),
                   w, h, self->format_.width, self->format_.height);
      return;
    }
    std::uint32_t stride = 0, size = 0;
    switch (info.format) {
      case SPA_VIDEO_FORMAT_YUY2:
        stride = static_cast<std::uint32_t>(w * 2);
        size = stride * static_cast<std::uint32_t>(h);
        break;
      case SPA_VIDEO_FORMAT_I420:
      case SPA_VIDEO_FORMAT_NV12:
        stride = static_cast<std::uint32_t>(w);
        size = stride * static_cast<std::uint32_t>(h) * 3 / 2;
        break;
      default:
        spdlog::warn("{}: the consumer asked for a format that is not offered ({})",
                     self->name(), static_cast<unsigned>(info.format));
        return;
    }
    self->width_ = w;
    self->height_ = h;
    self->stride_ = stride;
    self->size_ = size;
    self->spa_format_.store(info.format);
    spdlog::info("{}: format {} {}x{} @ {}/{}", self->name(), format_name(info.format), w,
                 h, info.framerate.num, info.framerate.denom);

    std::uint8_t pod[1024];
    spa_pod_builder b{};
    spa_pod_builder_init(&b, pod, sizeof(pod));
    spa_pod_frame f{}, choice{};
    const spa_pod* params[2];
    spa_pod_builder_push_object(&b, &f, SPA_TYPE_OBJECT_ParamBuffers, SPA_PARAM_Buffers);
    spa_pod_builder_prop(&b, SPA_PARAM_BUFFERS_buffers, 0);
    spa_pod_builder_push_choice(&b, &choice, SPA_CHOICE_Range, 0);
    spa_pod_builder_int(&b, 4);
    spa_pod_builder_int(&b, 2);
    spa_pod_builder_int(&b, 8);
    spa_pod_builder_pop(&b, &choice);
    spa_pod_builder_prop(&b, SPA_PARAM_BUFFERS_blocks, 0);
    spa_pod_builder_int(&b, 1);
    spa_pod_builder_prop(&b, SPA_PARAM_BUFFERS_size, 0);
    spa_pod_builder_int(&b, static_cast<std::int32_t>(size));
    spa_pod_builder_prop(&b, SPA_PARAM_BUFFERS_stride, 0);
    spa_pod_builder_int(&b, static_cast<std::int32_t>(stride));
    spa_pod_builder_prop(&b, SPA_PARAM_BUFFERS_dataType, 0);
    spa_pod_builder_push_choice(&b, &choice, SPA_CHOICE_Flags, 0);
    spa_pod_builder_int(&b, (1 << SPA_DATA_MemFd) | (1 << SPA_DATA_MemPtr));
    spa_pod_builder_pop(&b, &choice);
    params[0] = static_cast<const spa_pod*>(spa_pod_builder_pop(&b, &f));
    spa_pod_builder_push_object(&b, &f, SPA_TYPE_OBJECT_ParamMeta, SPA_PARAM_Meta);
    spa_pod_builder_prop(&b, SPA_PARAM_META_type, 0);
    spa_pod_builder_id(&b, SPA_META_Header);
    spa_pod_builder_prop(&b, SPA_PARAM_META_size, 0);
    spa_pod_builder_int(&b, sizeof(spa_meta_header));
    params[1] = static_cast<const spa_pod*>(spa_pod_builder_pop(&b, &f));
    pw_stream_update_params(self->stream_, params, 2);
  }

  static constexpr pw_core_events kCoreEvents = [] {
    pw_core_events e{};
    e.version = PW_VERSION_CORE_EVENTS;
    e.error = &PipewireSink::on_core_error;
    return e;
  }();
  static constexpr pw_registry_events kRegistryEvents = [] {
    pw_registry_events e{};
    e.version = PW_VERSION_REGISTRY_EVENTS;
    e.global = &PipewireSink::on_global;
    e.global_remove = &PipewireSink::on_global_remove;
    return e;
  }();
  static constexpr pw_stream_events kStreamEvents = [] {
    pw_stream_events e{};
    e.version = PW_VERSION_STREAM_EVENTS;
    e.state_changed = &PipewireSink::on_state_changed;
    e.param_changed = &PipewireSink::on_param_changed;
    return e;
  }();

  PipewireNames names_;
  OutputFormat format_;
  pw_thread_loop* loop_ = nullptr;
  pw_context* context_ = nullptr;
  pw_core* core_ = nullptr;
  pw_registry* registry_ = nullptr;
  pw_stream* stream_ = nullptr;
  spa_source* timer_ = nullptr;
  spa_hook core_listener_{};
  spa_hook registry_listener_{};
  spa_hook stream_listener_{};
  bool started_ = false;
  bool closed_ = false;

  // Loop-thread state (the loop lock guards it; write() reads it under the lock).
  bool reconnect_ = false;
  bool no_server_said_ = false;
  bool lost_ = false;
  bool stream_error_said_ = false;
  bool buffer_warned_ = false;
  std::uint32_t node_id_ = SPA_ID_INVALID;
  std::map<std::uint32_t, std::uint32_t> links_;  // link id -> its output node
  int width_ = 0, height_ = 0;
  std::uint32_t stride_ = 0, size_ = 0;

  // Read by status() from any thread.
  std::atomic<State> state_{State::kConnecting};
  std::atomic<std::uint32_t> spa_format_{0};  // 0: none negotiated
  std::atomic<int> consumers_{0};
  std::atomic<std::uint64_t> delivered_{0};
  std::atomic<std::uint64_t> dropped_{0};

  // The output thread's own.
  std::uint64_t sequence_ = 0;
  cv::Mat scratch_;                   // bgr_to_yuyv's staging
  std::vector<std::uint8_t> staging_;  // a converted frame, before it is copied to PipeWire
  std::vector<std::uint8_t> chroma_;  // NV12: the I420 chroma planes, interleaved back
};

}  // namespace

Result<std::unique_ptr<Sink>> open_pipewire_sink(const Spec& spec, const OutputFormat& format) {
  auto names = pipewire_names(spec);
  if (!names) return names.error();
  if (format.width <= 0 || format.height <= 0 || format.width % 2 || format.height % 2 ||
      format.fps <= 0) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("sink '{}': output {}x{} at {} fps: width and height must be "
                                  "positive and even, fps positive",
                                  spec.str(), format.width, format.height, format.fps));
  }
  auto sink = std::make_unique<PipewireSink>(std::move(*names), format);
  if (auto r = sink->start(); !r) return r.error();
  return std::unique_ptr<Sink>(std::move(sink));
}

#else  // !GUISE_HAVE_PIPEWIRE

bool pipewire_supported() { return false; }

Result<std::unique_ptr<Sink>> open_pipewire_sink(const Spec& spec, const OutputFormat&) {
  if (auto names = pipewire_names(spec); !names) return names.error();
  return make_error(Errc::kUnsupported,
                    fmt::format("sink '{}': this guised was built without PipeWire "
                                "(libpipewire-0.3 was not found at build time); install "
                                "libpipewire-0.3-dev and build again, or use a v4l2 or y4m sink",
                                spec.str()));
}

#endif

}  // namespace guise::io
