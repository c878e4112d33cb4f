#include "config/config.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <future>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "support/data.hpp"

namespace guise::config {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr const char* kOrigin = "/tmp/t.toml";

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << "cannot read " << path;
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_text(const fs::path& path, std::string_view text) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path);
  out << text;
  ASSERT_TRUE(out) << "cannot write " << path;
}

/// The error message of parsing \p text, or a test failure if it parsed.
std::string error_of(std::string_view text) {
  auto r = parse_config(text, kOrigin);
  EXPECT_FALSE(r.ok()) << "expected an error for:\n" << text;
  if (r.ok()) return {};
  EXPECT_EQ(r.error().code, Errc::kInvalidArgument);
  return r.error().message;
}

/// Sets (or unsets, for nullptr) an environment variable for one scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    if (value) {
      setenv(name, value, 1);
    } else {
      unsetenv(name);
    }
  }
  ~ScopedEnv() {
    if (old_) {
      setenv(name_, old_->c_str(), 1);
    } else {
      unsetenv(name_);
    }
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

/// Uncomments every `# key = value` line, as a user editing the shipped file would.
std::string uncomment_assignments(const std::string& text) {
  static const std::regex kCommentedAssignment(R"(^# ?([a-z_]+ = .*)$)",
                                               std::regex::multiline);
  return std::regex_replace(text, kCommentedAssignment, "$1");
}

// --- defaults and the shipped files ---------------------------------------------------

TEST(Config, EmptyTextGivesDefaultsAndDefaultsAreValid) {
  auto r = parse_config("", kOrigin);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(*r, Config{});
  EXPECT_TRUE(validate(Config{}).ok());
}

TEST(Config, ShippedFileUncommentedYieldsExactlyTheDefaults) {
  const fs::path path = test::source_dir() / "config/guise.toml";
  const std::string text = read_text(path);
  // As shipped (all commented out) and with every key written out, the result is the same.
  auto as_shipped = parse_config(text, path.string());
  ASSERT_TRUE(as_shipped.ok()) << as_shipped.error().message;
  EXPECT_EQ(*as_shipped, Config{});
  const std::string uncommented = uncomment_assignments(text);
  ASSERT_NE(uncommented, text);
  auto r = parse_config(uncommented, path.string() + " (uncommented)");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(*r, Config{});
}

TEST(Config, ShippedFileSetsEveryKeyInItsTable) {
  // With the test above this pins every key's default in the file to the struct's.
  const std::string text =
      uncomment_assignments(read_text(test::source_dir() / "config/guise.toml"));
  std::istringstream lines(text);
  std::string line, table;
  std::set<std::string> seen;
  static const std::regex kHeader(R"(^\[([a-z_]+)\]\s*$)");
  static const std::regex kAssignment(R"(^([a-z_]+) = .*$)");
  std::smatch m;
  while (std::getline(lines, line)) {
    if (std::regex_match(line, m, kHeader)) {
      table = m[1];
    } else if (std::regex_match(line, m, kAssignment)) {
      EXPECT_TRUE(seen.insert(table + "." + m[1].str()).second) << "twice: " << line;
    }
  }
  for (const std::string& key : config_keys()) EXPECT_TRUE(seen.count(key)) << key << " missing";
  EXPECT_EQ(seen.size(), config_keys().size());
}

// Each enum key's values come from one table: the parser takes each, and the docs' row of
// the key lists each (camera.format once refused i420, which capture decodes).
TEST(Config, EveryChoiceOfAnEnumKeyIsParsedAndDocumented) {
  const std::string docs = read_text(test::source_dir() / "docs/config.md");
  int enums = 0;
  for (const std::string& key : config_keys()) {
    const auto choices = config_choices(key);
    if (choices.empty()) continue;
    ++enums;
    const auto row_at = docs.find("| `" + key + "` |");
    ASSERT_NE(row_at, std::string::npos) << key;
    const std::string row = docs.substr(row_at, docs.find('\n', row_at) - row_at);
    for (const std::string& v : choices) {
      EXPECT_THAT(row, HasSubstr("`" + v + "`")) << "docs/config.md's row of " << key;
      Config c;
      EXPECT_TRUE(set_value(c, key, v).ok()) << key << " = " << v;
    }
  }
  EXPECT_GE(enums, 6) << "camera.format, output.format, render.backend/framing/mouth, log_level";
  const auto capture = config_choices("camera.format");
  EXPECT_EQ(capture.size(), std::size(kCaptureFormats) + 1) << "auto and every decoded format";
  EXPECT_NE(std::find(capture.begin(), capture.end(), "i420"), capture.end());
}

// camera.format is typed: "auto" is no format (the camera's own choice), every other name
// is the decoded format, and a value set back to "auto" clears it again.
TEST(Config, CameraFormatAutoIsNoFormat) {
  Config c;
  EXPECT_EQ(c.camera.format, std::nullopt);
  ASSERT_TRUE(set_value(c, "camera.format", "i420").ok());
  EXPECT_EQ(c.camera.format, PixelFormat::kI420);
  ASSERT_TRUE(set_value(c, "camera.format", "auto").ok());
  EXPECT_EQ(c.camera.format, std::nullopt);
  const auto bad = set_value(c, "camera.format", "h264");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(c.camera.format, std::nullopt) << "a refused value leaves the old one";
  ASSERT_FALSE(set_value(c, "output.format", "auto").ok()) << "an output has one format";
}

TEST(Config, DocsDescribeEveryKey) {
  const std::string docs = read_text(test::source_dir() / "docs/config.md");
  for (const std::string& key : config_keys()) {
    EXPECT_THAT(docs, HasSubstr("`" + key + "`")) << "docs/config.md does not describe " << key;
  }
}

// --- values ---------------------------------------------------------------------------

TEST(Config, ParsesEveryKindOfValue) {
  auto r = parse_config(R"(
[camera]
source = "v4l2:/dev/video2"
width = 1280
height = 720
fps = 29.97
format = "mjpeg"
[output]
sinks = ["v4l2:/dev/video10", "y4m:/tmp/out.y4m"]
width = 640
height = 360
fps = 15
format = "i420"
[render]
backend = "cpu"
background = "#00b140"
texture_weight = 0
[tracking]
smoothing = 0.5
[transfer]
alpha = 1
[daemon]
log_level = "debug"
socket = "/run/user/1000/g.sock"
)", kOrigin);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->camera.source, "v4l2:/dev/video2");
  EXPECT_EQ(r->camera.width, 1280);
  EXPECT_DOUBLE_EQ(r->camera.fps, 29.97);
  EXPECT_EQ(r->camera.format, PixelFormat::kMjpeg);
  EXPECT_EQ(r->output.sinks, (std::vector<std::string>{"v4l2:/dev/video10", "y4m:/tmp/out.y4m"}));
  EXPECT_EQ(r->output.height, 360);
  EXPECT_EQ(r->output.fps, 15);
  EXPECT_EQ(r->output.format, PixelFormat::kI420);
  EXPECT_EQ(r->render.backend, RenderBackend::kCpu);
  EXPECT_EQ(r->render.background, "#00b140");
  EXPECT_DOUBLE_EQ(r->render.texture_weight, 0.0);  // an integer where a number goes is fine
  EXPECT_DOUBLE_EQ(r->tracking.smoothing, 0.5);
  EXPECT_DOUBLE_EQ(r->transfer.alpha, 1.0);
  EXPECT_EQ(r->daemon.log_level, "debug");
  EXPECT_EQ(r->daemon.socket, "/run/user/1000/g.sock");
  // Untouched keys keep their defaults.
  EXPECT_EQ(r->avatar.name, "mask");
  EXPECT_EQ(r->render.framing, Framing::kPortrait);
}

TEST(Config, DottedKeysAndInlineTablesWork) {
  auto r = parse_config("camera.fps = 15\noutput = { width = 640, height = 480 }\n", kOrigin);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_DOUBLE_EQ(r->camera.fps, 15.0);
  EXPECT_EQ(r->output.width, 640);
  EXPECT_EQ(r->output.height, 480);
}

TEST(Config, ApplyKeepsTheBaseForAbsentKeys) {
  Config base;
  base.camera.fps = 15;
  base.output.sinks = {"preview"};
  auto r = apply_config(base, "[output]\nsinks = [\"y4m:/tmp/a.y4m\"]\n", kOrigin);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_DOUBLE_EQ(r->camera.fps, 15.0);
  EXPECT_EQ(r->output.sinks, std::vector<std::string>{"y4m:/tmp/a.y4m"});  // replaced
}

// --- error messages -------------------------------------------------------------------

TEST(ConfigErrors, UnknownKeyNamesLineAndSuggestsTheClosestKey) {
  const std::string msg = error_of("[camera]\nwidth = 640\nfsp = 30\n");
  EXPECT_THAT(msg, HasSubstr("/tmp/t.toml:3:1: unknown key camera.fsp"));
  EXPECT_THAT(msg, HasSubstr("did you mean camera.fps?"));
}

TEST(ConfigErrors, UnknownKeyWithoutNearMatchListsTheTablesKeys) {
  const std::string msg = error_of("[avatar]\ncolour = \"red\"\n");
  EXPECT_THAT(msg, HasSubstr("/tmp/t.toml:2:1: unknown key avatar.colour"));
  EXPECT_THAT(msg, HasSubstr("the keys of [avatar] are name, directory"));
}

TEST(ConfigErrors, KeyInTheWrongTableSaysWhereItBelongs) {
  const std::string msg = error_of("[camera]\nsinks = [\"preview\"]\n");
  EXPECT_THAT(msg, HasSubstr("/tmp/t.toml:2:1: unknown key camera.sinks"));
  EXPECT_THAT(msg, HasSubstr("sinks belongs in [output]"));
}

TEST(ConfigErrors, UnknownTableSuggestsTheClosestTable) {
  const std::string msg = error_of("# comment\n[camra]\nfps = 30\n");
  EXPECT_THAT(msg, HasSubstr("/tmp/t.toml:2:"));
  EXPECT_THAT(msg, HasSubstr("unknown table [camra]; did you mean [camera]?"));
  const std::string other = error_of("[network]\nport = 1\n");
  EXPECT_THAT(other, HasSubstr("the tables are camera, output, avatar, render, tracking, "
                               "transfer, daemon"));
}

TEST(ConfigErrors, TopLevelKeyIsToldWhichTableToGoIn) {
  const std::string msg = error_of("fps = 30\n");
  EXPECT_THAT(msg, HasSubstr("/tmp/t.toml:1:1: key fps is outside any table; move it under "
                             "[camera] or [output]"));
  EXPECT_THAT(error_of("colour = 1\n"),
              HasSubstr("/tmp/t.toml:1:1: unknown key colour outside any table; keys go below a "
                        "table header, and the tables are camera, output"));
}

TEST(ConfigErrors, TableWrittenAsValue) {
  const std::string msg = error_of("camera = 5\n");
  EXPECT_THAT(msg, HasSubstr("/tmp/t.toml:1:10: camera: expected a table, got an integer 5"));
}

TEST(ConfigErrors, StringWhereANumberGoesSaysDropTheQuotes) {
  const std::string msg = error_of("[camera]\nfps = \"30\"\n");
  EXPECT_THAT(msg, HasSubstr("/tmp/t.toml:2:7: camera.fps: expected a number from 1 to 120, got "
                             "a string \"30\"; write it without quotes: fps = 30"));
}

TEST(ConfigErrors, WrongTypes) {
  EXPECT_THAT(error_of("[output]\nwidth = 1280.5\n"),
              HasSubstr("/tmp/t.toml:2:9: output.width: expected a whole number from 16 to 7680, "
                        "got a number 1280.5; write e.g. width = 1280"));
  EXPECT_THAT(error_of("[avatar]\nname = 3\n"),
              HasSubstr("/tmp/t.toml:2:8: avatar.name: expected a string, got an integer 3; put "
                        "the value in double quotes, e.g. name = \"mask\""));
  EXPECT_THAT(error_of("[render]\nbackend = true\n"),
              HasSubstr("render.backend: expected a string, got true"));
  EXPECT_THAT(error_of("[output]\nsinks = \"preview\"\n"),
              HasSubstr("output.sinks: expected an array of sink specs, got a string "
                        "\"preview\"; write e.g. sinks = [\"preview\"]"));
  EXPECT_THAT(error_of("[output]\nsinks = [\"preview\", 5]\n"),
              HasSubstr("output.sinks: entry 2 is an integer 5"));
  EXPECT_THAT(error_of("[camera]\nfps = [30]\n"),
              HasSubstr("camera.fps: expected a number from 1 to 120, got an array"));
}

TEST(ConfigErrors, OutOfRangeValuesNameTheRangeAndAnExample) {
  EXPECT_THAT(error_of("[camera]\nfps = 500\n"),
              HasSubstr("/tmp/t.toml:2:7: camera.fps: 500 is out of range: expected a number "
                        "from 1 to 120, e.g. fps = 30"));
  EXPECT_THAT(error_of("[camera]\nwidth = 8\n"),
              HasSubstr("camera.width: 8 is out of range: expected a whole number from 16 to "
                        "7680, e.g. width = 640"));
  EXPECT_THAT(error_of("[output]\nfps = 0\n"), HasSubstr("output.fps: 0 is out of range"));
  EXPECT_THAT(error_of("[tracking]\nsmoothing = 0\n"),
              HasSubstr("tracking.smoothing: 0 is out of range: expected a number greater than "
                        "0 and at most 1000, e.g. smoothing = 1"));
  EXPECT_THAT(error_of("[transfer]\nalpha = 1.5\n"),
              HasSubstr("transfer.alpha: 1.5 is out of range: expected a number from 0 to 1"));
  EXPECT_THAT(error_of("[render]\ntexture_weight = -0.1\n"),
              HasSubstr("render.texture_weight: -0.1 is out of range"));
  EXPECT_THAT(error_of("[camera]\nfps = nan\n"), HasSubstr("camera.fps: nan is out of range"));
  EXPECT_THAT(error_of("[camera]\nstall_timeout = inf\n"),
              HasSubstr("camera.stall_timeout: inf is out of range"));
  // Far outside int: no silent wrap-around.
  EXPECT_THAT(error_of("[output]\nheight = 4294967296\n"),
              HasSubstr("output.height: 4294967296 is out of range"));
}

TEST(ConfigErrors, SmoothingBeyondWhatThePipelineTakesIsAFileError) {
  // The file accepted any positive cutoff and the pipeline then refused it at start, with
  // no file, line or key.
  EXPECT_THAT(error_of("[tracking]\nsmoothing = 2000\n"),
              HasSubstr("/tmp/t.toml:2:13: tracking.smoothing: 2000 is out of range: expected a "
                        "number greater than 0 and at most 1000"));
  EXPECT_THAT(error_of("[tracking]\nsmoothing_beta = 1e308\n"),
              HasSubstr("/tmp/t.toml:2:18: tracking.smoothing_beta: 1e+308 is out of range: "
                        "expected a number from 0 to 1000"));
  EXPECT_TRUE(parse_config("[tracking]\nsmoothing = 1000\nsmoothing_beta = 1000\n", kOrigin).ok());
}

TEST(ConfigErrors, OutputHeightStopsAt4320) {
  EXPECT_THAT(error_of("[output]\nheight = 4322\n"),
              HasSubstr("output.height: 4322 is out of range: expected a whole number from 16 to "
                        "4320"));
  EXPECT_TRUE(parse_config("[output]\nwidth = 7680\nheight = 4320\n", kOrigin).ok());
}

TEST(ConfigErrors, PathsMustBeOfTheRightKind) {
  const fs::path dir = test::temp_dir("kinds");
  write_text(dir / "file", "x");
  EXPECT_THAT(error_of("[avatar]\ndirectory = \"" + (dir / "file").string() + "\"\n"),
              HasSubstr("avatar.directory: \"" + (dir / "file").string() +
                        "\" is a regular file, not a folder"));
  EXPECT_THAT(error_of("[avatar]\ndirectory = \"/etc/passwd\"\n"), HasSubstr("not a folder"));
  EXPECT_TRUE(parse_config("[avatar]\ndirectory = \"" + dir.string() + "\"\n", kOrigin).ok());
  // Created on the first import.
  EXPECT_TRUE(parse_config("[avatar]\ndirectory = \"" + (dir / "new").string() + "\"\n", kOrigin).ok());
  EXPECT_THAT(error_of("[render]\nbackground = \"/dev/zero\"\n"),
              HasSubstr("/tmp/t.toml:2:14: render.background: \"/dev/zero\" is a character "
                        "device, not a regular image file"));
  EXPECT_THAT(error_of("[render]\nbackground = \"" + dir.string() + "\"\n"),
              HasSubstr("is a folder, not a regular image file"));
}

TEST(ConfigErrors, OddOutputSizeSaysWhyItMustBeEven) {
  const std::string msg = error_of("[output]\nwidth = 1279\n");
  EXPECT_THAT(msg, HasSubstr("/tmp/t.toml:2:9: output.width: 1279 is odd: YUYV and I420"));
  EXPECT_THAT(msg, HasSubstr("write e.g. width = 1280"));
  // Capture sizes are the camera's business: odd is fine there.
  EXPECT_TRUE(parse_config("[camera]\nwidth = 641\n", kOrigin).ok());
}

TEST(ConfigErrors, EnumValuesListTheChoices) {
  EXPECT_THAT(error_of("[render]\nbackend = \"gl\"\n"),
              HasSubstr("/tmp/t.toml:2:11: render.backend: \"gl\" is not one of auto, gles, cpu; "
                        "write e.g. backend = \"auto\""));
  EXPECT_THAT(error_of("[render]\nbackend = \"cpux\"\n"), HasSubstr("did you mean \"cpu\"?"));
  EXPECT_THAT(error_of("[output]\nformat = \"rgb24\"\n"),
              HasSubstr("output.format: \"rgb24\" is not one of yuyv, i420"));
  EXPECT_THAT(error_of("[camera]\nformat = \"h264\"\n"),
              HasSubstr("camera.format: \"h264\" is not one of auto, yuyv, mjpeg, nv12, i420"));
  EXPECT_THAT(error_of("[daemon]\nlog_level = \"warning\"\n"),
              HasSubstr("daemon.log_level: \"warning\" is not one of trace, debug, info, warn, "
                        "error, critical, off; did you mean \"warn\"?"));
  EXPECT_THAT(error_of("[render]\nframing = \"fill\"\n"), HasSubstr("render.framing"));
  EXPECT_THAT(error_of("[render]\nmouth = \"none\"\n"), HasSubstr("render.mouth"));
}

TEST(ConfigErrors, StringRules) {
  EXPECT_THAT(error_of("[render]\nbackground = \"#12345\"\n"),
              HasSubstr("render.background: \"#12345\" is not a colour"));
  EXPECT_THAT(error_of("[render]\nbackground = \"\"\n"), HasSubstr("render.background: is empty"));
  EXPECT_TRUE(parse_config("[render]\nbackground = \"/home/u/beach.jpg\"\n", kOrigin).ok());
  EXPECT_THAT(error_of("[daemon]\nsocket = \"guise.sock\"\n"),
              HasSubstr("daemon.socket: \"guise.sock\" is not an absolute path"));
  EXPECT_THAT(error_of("[daemon]\nsocket = \"/" + std::string(200, 'a') + "\"\n"),
              HasSubstr("a Unix socket path holds at most 107"));
  EXPECT_THAT(error_of("[avatar]\nname = \"\"\n"), HasSubstr("avatar.name: is empty"));
  EXPECT_THAT(error_of("[output]\nsinks = [\"\"]\n"), HasSubstr("output.sinks: entry 1 is empty"));
}

TEST(ConfigErrors, SyntaxErrorNamesLineAndColumn) {
  const std::string msg = error_of("[camera]\nwidth = 640\nfps = = 30\n");
  EXPECT_THAT(msg, HasSubstr("/tmp/t.toml:3:7: TOML syntax error: "));
  EXPECT_THAT(error_of("[camera\n"), HasSubstr("/tmp/t.toml:1:"));
  EXPECT_THAT(error_of("[camera]\nsource = \"unterminated\n"), HasSubstr("/tmp/t.toml:2:"));
  EXPECT_THAT(error_of("[camera]\nfps = 30\nfps = 25\n"), HasSubstr("/tmp/t.toml:3:"));
  // Not UTF-8: an error value, never an exception.
  EXPECT_THAT(error_of("\xff\xfe[camera]\n"), HasSubstr("TOML syntax error"));
}

TEST(ConfigErrors, EveryProblemIsReportedInLineOrder) {
  const std::string msg = error_of("[output]\nwidth = 1279\n[camera]\nfps = 500\nfsp = 1\n");
  const auto fps = msg.find("/tmp/t.toml:4:7: camera.fps");
  const auto fsp = msg.find("/tmp/t.toml:5:1: unknown key camera.fsp");
  const auto width = msg.find("/tmp/t.toml:2:9: output.width");
  ASSERT_NE(fps, std::string::npos) << msg;
  ASSERT_NE(fsp, std::string::npos) << msg;
  ASSERT_NE(width, std::string::npos) << msg;
  EXPECT_LT(width, fps);
  EXPECT_LT(fps, fsp);
}

// --- validate() -----------------------------------------------------------------------

TEST(Validate, ReportsOverriddenValuesByKey) {
  Config c;
  c.camera.fps = 500;
  c.output.height = 721;
  c.output.format = PixelFormat::kNv12;
  c.render.backend = static_cast<RenderBackend>(7);  // a value with no name
  auto r = validate(c);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kInvalidArgument);
  const std::string& msg = r.error().message;
  EXPECT_THAT(msg, HasSubstr("camera.fps: 500 is out of range: expected a number from 1 to 120"));
  EXPECT_THAT(msg, HasSubstr("output.height: 721 is odd"));
  EXPECT_THAT(msg, HasSubstr("output.format: \"nv12\" is not one of yuyv, i420"));
  EXPECT_THAT(msg, HasSubstr("render.backend: holds no valid value (7); use auto, gles, cpu"));
}

// --- set_value(): live settings -----------------------------------------------------

/// The error of setting \p key to \p text on a default Config, which must stay unchanged.
std::string set_error(std::string_view key, std::string_view text) {
  Config c;
  auto r = set_value(c, key, text);
  EXPECT_FALSE(r.ok()) << key << " = '" << text << "' was accepted";
  EXPECT_EQ(c, Config{}) << "a refused value changed the config";
  return r.ok() ? std::string() : r.error().message;
}

TEST(SetValue, AppliesTheFilesRuleToText) {
  Config c;
  ASSERT_TRUE(set_value(c, "smoothing", "0.5").ok());
  EXPECT_DOUBLE_EQ(c.tracking.smoothing, 0.5);
  ASSERT_TRUE(set_value(c, "transfer.alpha", "0.25").ok());
  EXPECT_DOUBLE_EQ(c.transfer.alpha, 0.25);
  ASSERT_TRUE(set_value(c, "background", "#00b140").ok());
  EXPECT_EQ(c.render.background, "#00b140");
  ASSERT_TRUE(set_value(c, "log_level", "debug").ok());
  EXPECT_EQ(c.daemon.log_level, "debug");
  ASSERT_TRUE(set_value(c, "output.width", "640").ok());
  EXPECT_EQ(c.output.width, 640);
}

TEST(SetValue, RangesAreTheConfigFilesRanges) {
  // `set smoothing 1e308` used to answer ok while the pipeline refused it in the log.
  EXPECT_THAT(set_error("smoothing", "1e308"),
              HasSubstr("smoothing: 1e+308 is out of range: expected a number greater than 0 and "
                        "at most 1000"));
  EXPECT_THAT(set_error("alpha", "7"), HasSubstr("alpha: 7 is out of range: expected a number "
                                                 "from 0 to 1"));
  EXPECT_THAT(set_error("texture_weight", "-0.5"), HasSubstr("out of range"));
  EXPECT_THAT(set_error("output.width", "1279"), HasSubstr("1279 is odd"));
  EXPECT_THAT(set_error("mouth", "none"), HasSubstr("\"none\" is not one of user, synthetic"));
  EXPECT_THAT(set_error("log_level", "bogus"), HasSubstr("is not one of trace"));
}

TEST(SetValue, OneStrictNumberParserForEverySetting) {
  // " 0.5" was accepted (strtod skips leading space) while "0.5 " was not.
  for (const char* text : {" 0.5", "0.5 ", "1e999", "nan", "inf", "-inf", "0.5x", "+0.5"}) {
    EXPECT_THAT(set_error("alpha", text), HasSubstr("alpha: '" + std::string(text) + "' is "))
        << '"' << text << '"';
  }
  EXPECT_THAT(set_error("alpha", ""), HasSubstr("alpha: is empty"));
  EXPECT_THAT(set_error("output.fps", "30.0"), HasSubstr("is not a whole number"));
  EXPECT_THAT(set_error("output.fps", "0x1e"), HasSubstr("is not a whole number"));
}

TEST(SetValue, ADeviceAsBackgroundIsNotAnImage) {
  // Was reported as "not found".
  EXPECT_THAT(set_error("background", "/dev/zero"),
              HasSubstr("background: \"/dev/zero\" is a character device, not a regular image "
                        "file"));
}

TEST(SetValue, UnknownAmbiguousAndUnsettableKeys) {
  Config c;
  auto unknown = set_value(c, "colour", "red");
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error().code, Errc::kNotFound);
  EXPECT_THAT(unknown.error().message, HasSubstr("no config key colour"));
  EXPECT_THAT(set_error("width", "640"), HasSubstr("more than one table: write TABLE.width"));
  EXPECT_THAT(set_error("output.sinks", "preview"), HasSubstr("cannot be set from one value"));
}

// --- lookup ---------------------------------------------------------------------------

TEST(SearchPath, XdgConfigHomeComesFirstThenEtcXdg) {
  const fs::path dir = test::temp_dir("xdg");
  ScopedEnv xdg("XDG_CONFIG_HOME", dir.c_str());
  ScopedEnv dirs("XDG_CONFIG_DIRS", nullptr);
  const auto path = config_search_path();
  ASSERT_GE(path.size(), 2u);
  EXPECT_EQ(path.front(), dir / "guise/guise.toml");
  // The Debian package's conffile.
  EXPECT_EQ(path.back(), fs::path("/etc/xdg/guise/guise.toml"));
}

TEST(SearchPath, XdgConfigDirsInOrderThenTheSystemFileOnce) {
  const fs::path dir = test::temp_dir("xdg");
  ScopedEnv xdg("XDG_CONFIG_HOME", dir.c_str());
  // Relative entries are invalid and skipped; /etc/xdg named by the session is not
  // repeated at the end.
  ScopedEnv dirs("XDG_CONFIG_DIRS", "/etc/xdg/xdg-desk:relative::/etc/xdg");
  auto path = config_search_path();
  ASSERT_GE(path.size(), 3u);
  EXPECT_EQ(path[0], dir / "guise/guise.toml");
  EXPECT_EQ(path[1], fs::path("/etc/xdg/xdg-desk/guise/guise.toml"));
  EXPECT_EQ(path[2], fs::path("/etc/xdg/guise/guise.toml"));
  EXPECT_EQ(std::count(path.begin(), path.end(), fs::path("/etc/xdg/guise/guise.toml")), 1);
  // A session that leaves /etc/xdg out still gets the packaged file last.
  ScopedEnv other("XDG_CONFIG_DIRS", "/opt/conf");
  path = config_search_path();
  ASSERT_GE(path.size(), 3u);
  EXPECT_EQ(path[1], fs::path("/opt/conf/guise/guise.toml"));
  EXPECT_EQ(path.back(), fs::path("/etc/xdg/guise/guise.toml"));
}

TEST(SearchPath, FallsBackToHomeDotConfig) {
  const fs::path home = test::temp_dir("home");
  ScopedEnv xdg("XDG_CONFIG_HOME", nullptr);
  ScopedEnv h("HOME", home.c_str());
  EXPECT_EQ(config_search_path().front(), home / ".config/guise/guise.toml");
  // The XDG spec says relative values are invalid and to be ignored.
  ScopedEnv relative("XDG_CONFIG_HOME", "relative/dir");
  EXPECT_EQ(config_search_path().front(), home / ".config/guise/guise.toml");
}

TEST(LoadConfig, UsesTheXdgFileWhenPresent) {
  const fs::path dir = test::temp_dir("load");
  ScopedEnv xdg("XDG_CONFIG_HOME", dir.c_str());
  write_text(dir / "guise/guise.toml", "[camera]\nfps = 12\n");
  fs::path from;
  auto r = load_config(std::nullopt, &from);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(from, dir / "guise/guise.toml");
  EXPECT_DOUBLE_EQ(r->camera.fps, 12.0);
}

TEST(LoadConfig, WithoutAnyFileGivesDefaults) {
  const fs::path dir = test::temp_dir("nofile");
  ScopedEnv xdg("XDG_CONFIG_HOME", dir.c_str());
  const auto path = config_search_path();
  for (std::size_t i = 1; i < path.size(); ++i) {
    if (fs::exists(path[i])) GTEST_SKIP() << path[i] << " exists on this machine";
  }
  fs::path from = "sentinel";
  auto r = load_config(std::nullopt, &from);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_TRUE(from.empty());
  EXPECT_EQ(*r, Config{});
}

TEST(LoadConfig, ExplicitPathWinsOverTheSearchPath) {
  const fs::path dir = test::temp_dir("explicit");
  ScopedEnv xdg("XDG_CONFIG_HOME", dir.c_str());
  write_text(dir / "guise/guise.toml", "[camera]\nfps = 12\n");
  write_text(dir / "mine.toml", "[camera]\nfps = 24\n");
  fs::path from;
  auto r = load_config(dir / "mine.toml", &from);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(from, dir / "mine.toml");
  EXPECT_DOUBLE_EQ(r->camera.fps, 24.0);
}

TEST(LoadConfig, MissingExplicitFileIsAnError) {
  const fs::path dir = test::temp_dir("missing");
  auto r = load_config(dir / "nope.toml");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kNotFound);
  EXPECT_THAT(r.error().message, HasSubstr((dir / "nope.toml").string() + " does not exist"));
}

TEST(LoadConfig, FolderInsteadOfFileIsAnIoError) {
  const fs::path dir = test::temp_dir("folder");
  auto r = load_config(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kIo);
  EXPECT_THAT(r.error().message, HasSubstr("is a folder, not a TOML file"));
}

TEST(LoadConfig, UnreadableFileIsAnIoError) {
  if (geteuid() == 0) GTEST_SKIP() << "running as root: file permissions do not stop reads";
  const fs::path dir = test::temp_dir("unreadable");
  write_text(dir / "guise.toml", "[camera]\n");
  ASSERT_EQ(chmod((dir / "guise.toml").c_str(), 0), 0);
  auto r = load_config(dir / "guise.toml");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kIo);
  EXPECT_THAT(r.error().message, HasSubstr("Permission denied"));
}

/// Runs load_config(\p path) on another thread; if it has not returned after a generous
/// bound, opens \p path for writing so that a blocked open() returns, and fails.
Result<Config> load_config_or_unblock(const fs::path& path) {
  auto loading = std::async(std::launch::async, [path] { return load_config(path); });
  if (loading.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
    ADD_FAILURE() << "load_config(" << path << ") blocked";
    const int fd = ::open(path.c_str(), O_WRONLY | O_NONBLOCK);
    if (fd >= 0) ::close(fd);
  }
  return loading.get();
}

TEST(LoadConfig, AFifoIsRefusedWithItsPathInsteadOfBlocking) {
  // open() on a fifo waited for a writer forever, and SIGTERM could then not stop guised.
  const fs::path dir = test::temp_dir("fifo");
  ASSERT_EQ(::mkfifo((dir / "guise.toml").c_str(), 0600), 0);
  auto r = load_config_or_unblock(dir / "guise.toml");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kIo);
  EXPECT_THAT(r.error().message,
              HasSubstr((dir / "guise.toml").string() + " is a fifo, not a regular file"));
}

TEST(LoadConfig, ADeviceIsRefused) {
  // /dev/null read as an empty file, i.e. silently the defaults. (Not /dev/zero here: a
  // regression would read it until memory runs out.)
  auto r = load_config("/dev/null");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kIo);
  EXPECT_THAT(r.error().message, HasSubstr("/dev/null is a character device, not a regular file"));
}

TEST(LoadConfig, AFifoOnTheSearchPathIsRefusedNotSkipped) {
  const fs::path dir = test::temp_dir("fifo-search");
  ScopedEnv xdg("XDG_CONFIG_HOME", dir.c_str());
  fs::create_directories(dir / "guise");
  ASSERT_EQ(::mkfifo((dir / "guise/guise.toml").c_str(), 0600), 0);
  auto loading = std::async(std::launch::async, [] { return load_config(std::nullopt); });
  if (loading.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
    ADD_FAILURE() << "load_config blocked on the fifo";
    const int fd = ::open((dir / "guise/guise.toml").c_str(), O_WRONLY | O_NONBLOCK);
    if (fd >= 0) ::close(fd);
  }
  auto r = loading.get();
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.error().message, HasSubstr("is a fifo, not a regular file"));
}

TEST(LoadConfig, BrokenFileOnTheSearchPathIsReportedNotSkipped) {
  const fs::path dir = test::temp_dir("broken");
  ScopedEnv xdg("XDG_CONFIG_HOME", dir.c_str());
  write_text(dir / "guise/guise.toml", "[camera]\nfps = 500\n");
  auto r = load_config(std::nullopt);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.error().message,
              HasSubstr((dir / "guise/guise.toml").string() + ":2:7: camera.fps"));
}

// --- drop-ins -------------------------------------------------------------------------

TEST(DropIns, AFifoNamedLikeADropInIsRefusedWithItsPath) {
  // It was skipped without a word; reading it would block.
  const fs::path dir = test::temp_dir("dropin-fifo");
  write_text(dir / "my.toml", "[camera]\nfps = 5\n");
  fs::create_directories(dir / "my.toml.d");
  ASSERT_EQ(::mkfifo((dir / "my.toml.d/50-fifo.toml").c_str(), 0600), 0);
  auto r = load_config_or_unblock(dir / "my.toml");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kIo);
  EXPECT_THAT(r.error().message, HasSubstr((dir / "my.toml.d/50-fifo.toml").string() +
                                           " is a fifo, not a regular file"));
}

TEST(DropIns, AppliedInNameOrderAfterTheMainFile) {
  const fs::path dir = test::temp_dir("dropins");
  ScopedEnv xdg("XDG_CONFIG_HOME", dir.c_str());
  const fs::path main = dir / "guise/guise.toml";
  write_text(main, "[camera]\nfps = 5\nwidth = 320\n[output]\nsinks = [\"preview\"]\n");
  write_text(dir / "guise/guise.toml.d/20-late.toml", "[camera]\nfps = 20\n");
  write_text(dir / "guise/guise.toml.d/10-early.toml", "[camera]\nfps = 10\nheight = 240\n");
  write_text(dir / "guise/guise.toml.d/99-sinks.toml", "[output]\nsinks = [\"y4m:/tmp/x.y4m\"]\n");
  write_text(dir / "guise/guise.toml.d/README", "not toml: ignored\n");
  write_text(dir / "guise/guise.toml.d/50-old.toml.bak", "[camera]\nfps = 99\n");
  fs::create_directories(dir / "guise/guise.toml.d/30-folder.toml");

  fs::path from;
  std::vector<fs::path> dropins;
  auto r = load_config(std::nullopt, &from, &dropins);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(from, main);
  EXPECT_EQ(dropins, (std::vector<fs::path>{dir / "guise/guise.toml.d/10-early.toml",
                                            dir / "guise/guise.toml.d/20-late.toml",
                                            dir / "guise/guise.toml.d/99-sinks.toml"}));
  EXPECT_DOUBLE_EQ(r->camera.fps, 20.0);  // the last drop-in wins
  EXPECT_EQ(r->camera.width, 320);        // from the main file
  EXPECT_EQ(r->camera.height, 240);       // from 10-early
  EXPECT_EQ(r->output.sinks, std::vector<std::string>{"y4m:/tmp/x.y4m"});
}

TEST(DropIns, ErrorNamesTheDropInFileAndLine) {
  const fs::path dir = test::temp_dir("dropin-error");
  write_text(dir / "my.toml", "[camera]\nfps = 5\n");
  write_text(dir / "my.toml.d/10-bad.toml", "\n[render]\nbakend = \"cpu\"\n");
  auto r = load_config(dir / "my.toml");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.error().message,
              HasSubstr((dir / "my.toml.d/10-bad.toml").string() +
                        ":3:1: unknown key render.bakend; did you mean render.backend?"));
}

TEST(DropIns, AbsentFolderGivesNoDropIns) {
  const fs::path dir = test::temp_dir("no-dropins");
  auto r = config_dropins(dir / "guise.toml");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_TRUE(r->empty());
}

TEST(DropIns, FileWhereTheFolderGoesIsAnError) {
  const fs::path dir = test::temp_dir("dropin-file");
  write_text(dir / "guise.toml.d", "oops\n");
  auto r = config_dropins(dir / "guise.toml");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kIo);
  EXPECT_THAT(r.error().message, HasSubstr("is not a folder"));
}

}  // namespace
}  // namespace guise::config
