// guisectl track INPUT --csv OUT: runs the face tracker over an image or a video and
// writes one CSV row per frame (docs/design.md, "Interfaces that stay stable").
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <system_error>

#include <CLI/CLI.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "command.hpp"
#include "offline.hpp"
#include "core/result.hpp"
#include "track/tracker.hpp"

namespace guise::cli {

namespace {

struct TrackArgs {
  std::string input;
  std::string csv;
};

int report(const Error& e) {
  std::fprintf(stderr, "guisectl track: %s\n", e.message.c_str());
  return exit_code_for(e.code);
}

void write_header(std::ostream& out) {
  out << "frame,ok";
  for (int i = 0; i < track::kNumPoints; ++i) out << ",x" << i << ",y" << i;
  out << ",yaw,pitch,roll\n";
}

// Rows of frames without a confident face carry ok=0 and empty fields: no numbers that
// a consumer could mistake for a face.
void write_row(std::ostream& out, int frame, const track::FaceState& s) {
  char buf[64];
  out << frame << ',' << (s.ok ? 1 : 0);
  for (int i = 0; i < track::kNumPoints; ++i) {
    if (s.ok) {
      std::snprintf(buf, sizeof buf, ",%.2f,%.2f", s.points(i, 0), s.points(i, 1));
      out << buf;
    } else {
      out << ",,";
    }
  }
  if (s.ok) {
    std::snprintf(buf, sizeof buf, ",%.2f,%.2f,%.2f", s.pose.yaw_deg, s.pose.pitch_deg, s.pose.roll_deg);
    out << buf;
  } else {
    out << ",,,";
  }
  out << '\n';
}

int run_track(const TrackArgs& args) {
  std::error_code ec;
  if (!std::filesystem::exists(args.input, ec)) {
    return report(make_error(Errc::kNotFound, "input " + args.input +
                                                  " does not exist: give an image or a video file"));
  }
  if (!std::filesystem::is_regular_file(args.input, ec)) {
    return report(make_error(Errc::kInvalidArgument,
                             "input " + args.input + " is not a regular file: give an image or a video file"));
  }
  track::TrackerOptions opts;
  // Offline: thoroughness over speed, so small faces in photos are found too.
  opts.detector.fallback_full_resolution = true;
  auto tracker = track::Tracker::create(opts);
  if (!tracker) return report(tracker.error());

  // The CSV is created once the input has given its first frame: a bad input leaves none.
  std::ofstream out;
  auto open_out = [&]() -> bool {
    out.open(args.csv, std::ios::binary);
    if (out) write_header(out);
    return static_cast<bool>(out);
  };
  const auto cannot_write = [&] {
    return report(make_error(Errc::kIo, "cannot write " + args.csv +
                                            ": check the directory exists and is writable"));
  };
  int frames = 0, ok = 0;
  cv::Mat gray;
  const bool image = cv::haveImageReader(args.input);
  cv::Mat img = image ? cv::imread(args.input, cv::IMREAD_GRAYSCALE) : cv::Mat();
  if (!img.empty()) {
    if (!open_out()) return cannot_write();
    const auto s = tracker->process(img, 0);
    write_row(out, 0, s);
    frames = 1;
    ok = s.ok;
  } else {
    // FFmpeg only: the GStreamer backend prints assertion noise for files it cannot open.
    cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
    cv::VideoCapture cap(args.input, cv::CAP_FFMPEG);
    if (!cap.isOpened()) {
      return report(make_error(Errc::kCorrupt, "cannot decode " + args.input +
                                                   ": not an image or video OpenCV can read "
                                                   "(try converting it with ffmpeg)"));
    }
    double fps = cap.get(cv::CAP_PROP_FPS);
    if (!(fps > 1.0 && fps < 1000.0)) fps = 30.0;
    cv::Mat bgr;
    while (cap.read(bgr)) {
      if (frames == 0 && !open_out()) return cannot_write();
      if (bgr.channels() == 3) cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
      else if (bgr.channels() == 4) cv::cvtColor(bgr, gray, cv::COLOR_BGRA2GRAY);
      else gray = bgr;
      const auto t = static_cast<TimestampNs>(frames * 1e9 / fps);
      const auto s = tracker->process(gray, t);
      write_row(out, frames, s);
      ok += s.ok;
      ++frames;
    }
    if (frames == 0) {
      return report(make_error(Errc::kCorrupt, "no frame could be decoded from " + args.input +
                                                   ": the file is empty or corrupt"));
    }
  }
  out.flush();
  if (!out) return report(make_error(Errc::kIo, "writing " + args.csv + " failed (disk full?)"));
  std::fprintf(stderr, "guisectl track: %d frames, face tracked on %d; wrote %s\n", frames, ok,
               args.csv.c_str());
  return 0;
}

void register_track(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<TrackArgs>();
  CLI::App* sub = app.add_subcommand(
      "track", std::string(offline_help("track")));
  sub->add_option("INPUT", args->input, "image or video file")->required();
  sub->add_option("--csv", args->csv, "output CSV: frame,ok,x0,y0,...,x67,y67,yaw,pitch,roll")
      ->required();
  sub->callback([args, &exit_code] { exit_code = run_track(*args); });
}

GUISE_COMMAND(register_track);

}  // namespace

}  // namespace guise::cli
