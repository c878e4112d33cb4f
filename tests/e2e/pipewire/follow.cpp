// guise_pw_follow TARGET SECONDS: a PipeWire camera consumer that follows its target node
// across the producer's restart, as a browser tab that stays open does.
//
// GStreamer's pipewiresrc always connects with PW_STREAM_FLAG_DONT_RECONNECT, so it never
// sees a node that went away and came back. This consumer connects the way an application
// that wants to stay with "its" camera does: autoconnect to target.object = TARGET and no
// dont-reconnect, so that the session manager (WirePlumber) links it to the node of that
// name again when one appears. It asks for YUY2 and takes the producer's size and rate.
//
// It prints one line per event on stdout, flushed, for tests/e2e/pipewire/run to read:
//   state NAME [ERROR]           the stream's state changed
//   format YUY2 WxH              a format was negotiated (once per link)
//   frame SEQ MONOTONIC_S MEAN   a buffer: spa_meta_header.seq (-1 without it), the
//                                CLOCK_MONOTONIC time it arrived, its mean luma
// and exits 0 after SECONDS (or on SIGINT/SIGTERM), 1 when it cannot connect, 64 on usage.
#include <pipewire/pipewire.h>
#include <spa/param/video/format-utils.h>
#include <spa/pod/builder.h>

#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

namespace {

struct Follower {
  pw_main_loop* loop = nullptr;
  pw_stream* stream = nullptr;
  spa_video_info_raw format{};
};

double monotonic_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

void on_state_changed(void* data, pw_stream_state /*old*/, pw_stream_state state,
                      const char* error) {
  (void)data;
  std::printf("state %s%s%s\n", pw_stream_state_as_string(state), error != nullptr ? " " : "",
              error != nullptr ? error : "");
  std::fflush(stdout);
}

void on_param_changed(void* data, uint32_t id, const spa_pod* param) {
  auto* f = static_cast<Follower*>(data);
  if (param == nullptr || id != SPA_PARAM_Format) return;
  uint32_t media_type = 0;
  uint32_t media_subtype = 0;
  if (spa_format_parse(param, &media_type, &media_subtype) < 0 ||
      media_type != SPA_MEDIA_TYPE_video || media_subtype != SPA_MEDIA_SUBTYPE_raw) {
    return;
  }
  if (spa_format_video_raw_parse(param, &f->format) < 0) return;
  std::printf("format %s %ux%u\n", f->format.format == SPA_VIDEO_FORMAT_YUY2 ? "YUY2" : "other",
              f->format.size.width, f->format.size.height);
  std::fflush(stdout);
  // The sequence numbers come in spa_meta_header, which buffers carry only when the
  // consumer asks for it too (the stream keeps this param for later links).
  uint8_t pod_buffer[256];
  spa_pod_builder b = SPA_POD_BUILDER_INIT(pod_buffer, sizeof(pod_buffer));
  spa_pod_frame object{};
  spa_pod_builder_push_object(&b, &object, SPA_TYPE_OBJECT_ParamMeta, SPA_PARAM_Meta);
  spa_pod_builder_prop(&b, SPA_PARAM_META_type, 0);
  spa_pod_builder_id(&b, SPA_META_Header);
  spa_pod_builder_prop(&b, SPA_PARAM_META_size, 0);
  spa_pod_builder_int(&b, sizeof(spa_meta_header));
  const spa_pod* params[1] = {static_cast<const spa_pod*>(spa_pod_builder_pop(&b, &object))};
  pw_stream_update_params(f->stream, params, 1);
}

void on_process(void* data) {
  auto* f = static_cast<Follower*>(data);
  pw_buffer* b = pw_stream_dequeue_buffer(f->stream);
  if (b == nullptr) return;
  spa_buffer* buf = b->buffer;
  long long seq = -1;
  if (auto* h = static_cast<spa_meta_header*>(
          spa_buffer_find_meta_data(buf, SPA_META_Header, sizeof(spa_meta_header)))) {
    seq = static_cast<long long>(h->seq);
  }
  double mean = -1;
  if (buf->n_datas > 0 && buf->datas[0].data != nullptr && buf->datas[0].chunk != nullptr) {
    const auto* bytes = static_cast<const uint8_t*>(buf->datas[0].data) +
                        buf->datas[0].chunk->offset % buf->datas[0].maxsize;
    const uint32_t size = buf->datas[0].chunk->size;
    std::uint64_t sum = 0;
    std::uint64_t n = 0;
    for (uint32_t i = 0; i + 1 < size; i += 2 * 16) {  // YUY2: every other byte is Y
      sum += bytes[i];
      ++n;
    }
    if (n > 0) mean = static_cast<double>(sum) / static_cast<double>(n);
  }
  std::printf("frame %lld %.4f %.1f\n", seq, monotonic_s(), mean);
  std::fflush(stdout);
  pw_stream_queue_buffer(f->stream, b);
}

constexpr pw_stream_events kEvents = [] {
  pw_stream_events e{};
  e.version = PW_VERSION_STREAM_EVENTS;
  e.state_changed = &on_state_changed;
  e.param_changed = &on_param_changed;
  e.process = &on_process;
  return e;
}();

void quit(void* data, int /*signal*/) { pw_main_loop_quit(static_cast<Follower*>(data)->loop); }

void on_timeout(void* data, uint64_t /*expirations*/) {
  pw_main_loop_quit(static_cast<Follower*>(data)->loop);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3 || std::atof(argv[2]) <= 0) {
    std::fprintf(stderr, "usage: %s TARGET SECONDS\n"
                         "  follows the PipeWire node TARGET (its node.name) for SECONDS,\n"
                         "  across the node's disappearance and return\n", argv[0]);
    return 64;
  }
  pw_init(&argc, &argv);
  Follower f;
  f.loop = pw_main_loop_new(nullptr);
  if (f.loop == nullptr) {
    std::fprintf(stderr, "guise_pw_follow: no PipeWire main loop\n");
    return 1;
  }
  pw_loop* l = pw_main_loop_get_loop(f.loop);
  pw_loop_add_signal(l, SIGINT, &quit, &f);
  pw_loop_add_signal(l, SIGTERM, &quit, &f);
  spa_source* timer = pw_loop_add_timer(l, &on_timeout, &f);
  const double secs = std::atof(argv[2]);
  timespec when{static_cast<time_t>(secs), static_cast<long>((secs - static_cast<double>(
                                               static_cast<time_t>(secs))) * 1e9)};
  timespec never{0, 0};
  pw_loop_update_timer(l, timer, &when, &never, false);

  pw_properties* props = pw_properties_new(PW_KEY_MEDIA_TYPE, "Video", PW_KEY_MEDIA_CATEGORY,
                                           "Capture", PW_KEY_MEDIA_ROLE, "Camera",
                                           PW_KEY_TARGET_OBJECT, argv[1], nullptr);
  f.stream = pw_stream_new_simple(l, "guise-follow", props, &kEvents, &f);
  if (f.stream == nullptr) {
    std::fprintf(stderr, "guise_pw_follow: cannot create a stream (is a PipeWire server "
                         "running? PIPEWIRE_REMOTE, XDG_RUNTIME_DIR)\n");
    return 1;
  }
  uint8_t pod_buffer[1024];
  spa_pod_builder b = SPA_POD_BUILDER_INIT(pod_buffer, sizeof(pod_buffer));
  spa_pod_frame object{};
  spa_pod_builder_push_object(&b, &object, SPA_TYPE_OBJECT_Format, SPA_PARAM_EnumFormat);
  spa_pod_builder_prop(&b, SPA_FORMAT_mediaType, 0);
  spa_pod_builder_id(&b, SPA_MEDIA_TYPE_video);
  spa_pod_builder_prop(&b, SPA_FORMAT_mediaSubtype, 0);
  spa_pod_builder_id(&b, SPA_MEDIA_SUBTYPE_raw);
  spa_pod_builder_prop(&b, SPA_FORMAT_VIDEO_format, 0);
  spa_pod_builder_id(&b, SPA_VIDEO_FORMAT_YUY2);
  const spa_pod* params[1] = {static_cast<const spa_pod*>(spa_pod_builder_pop(&b, &object))};
  const int r = pw_stream_connect(
      f.stream, PW_DIRECTION_INPUT, PW_ID_ANY,
      static_cast<pw_stream_flags>(PW_STREAM_FLAG_AUTOCONNECT | PW_STREAM_FLAG_MAP_BUFFERS),
      params, 1);
  if (r < 0) {
    std::fprintf(stderr, "guise_pw_follow: cannot connect the stream: %s\n", std::strerror(-r));
    return 1;
  }
  pw_main_loop_run(f.loop);
  pw_stream_destroy(f.stream);
  pw_loop_destroy_source(l, timer);
  pw_main_loop_destroy(f.loop);
  pw_deinit();
  return 0;
}
