#include "pipeline/profile.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace guise::pipeline {
namespace {

namespace fs = std::filesystem;

UserProfile sample_profile() {
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> mm(-60.f, 60.f);
  UserProfile p;
  for (int i = 0; i < kNumPoints; ++i) {
    for (int k = 0; k < 3; ++k) p.neutral(i, k) = mm(rng);
  }
  p.eye_openness = {0.31f, 0.29f};
  p.gaze = {{{0.05f, -0.02f}, {0.04f, -0.01f}}};
  p.captured = "2026-12-21T22:40:00Z";
  ProfileExpression joy{"joy", p.neutral, "2026-12-21T22:41:00Z"};
  joy.shape.col(1).array() += 1.5f;
  p.expressions.push_back(joy);
  return p;
}

std::string read(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

struct TempDir {
  fs::path path;
  TempDir() {
    std::string t = (fs::temp_directory_path() / "guise-profile-XXXXXX").string();
    path = ::mkdtemp(t.data());
  }
  ~TempDir() { fs::remove_all(path); }
};

TEST(Profile, RoundTripKeepsEverythingToAMicrometre) {
  const UserProfile p = sample_profile();
  const std::string text = serialize_profile(p);
  auto back = parse_profile(text, "profile.json");
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_LT((back->neutral - p.neutral).cwiseAbs().maxCoeff(), 1e-3f);
  EXPECT_NEAR(back->eye_openness[1], 0.29f, 1e-4f);
  EXPECT_NEAR(back->gaze[0][0], 0.05f, 1e-4f);
  EXPECT_EQ(back->captured, p.captured);
  ASSERT_EQ(back->expressions.size(), 1u);
  EXPECT_EQ(back->expressions[0].name, "joy");
  EXPECT_LT((back->expressions[0].shape - p.expressions[0].shape).cwiseAbs().maxCoeff(), 1e-3f);
  // Deterministic: what was read back writes the same bytes.
  EXPECT_EQ(serialize_profile(*back), text);
}

// Each broken profile is refused with the JSON path of what is wrong.
TEST(Profile, ErrorsNameTheJsonPath) {
  const std::string good = serialize_profile(sample_profile());
  auto refuse = [](const std::string& text, const std::string& path) {
    auto r = parse_profile(text, "p.json");
    ASSERT_FALSE(r.ok()) << "accepted: " << text.substr(0, 80);
    EXPECT_NE(r.error().message.find("p.json: " + path + ":"), std::string::npos)
        << r.error().message;
    EXPECT_NE(r.error().message.find("calibrate --reset"), std::string::npos) << "what to do";
  };
  auto edited = [&](auto edit) {
    nlohmann::json j = nlohmann::json::parse(good);
    edit(j);
    return j.dump();
  };
  refuse("[1, 2]", "/");
  refuse(edited([](auto& j) { j.erase("version"); }), "/version");
  refuse(edited([](auto& j) { j["version"] = 2; }), "/version");
  refuse(edited([](auto& j) { j["neutral"]["shape"][12] = "nose"; }), "/neutral/shape/12");
  refuse(edited([](auto& j) { j["neutral"]["shape"][3][1] = 1e9; }), "/neutral/shape/3");
  refuse(edited([](auto& j) { j["neutral"]["shape"].erase(67); }), "/neutral/shape");
  refuse(edited([](auto& j) { j["neutral"]["eye_openness"][1] = -1; }), "/neutral/eye_openness/1");
  refuse(edited([](auto& j) { j["neutral"]["gaze"][0] = {0, 7}; }), "/neutral/gaze/0");
  refuse(edited([](auto& j) { j["expressions"]["../x"] = j["expressions"]["joy"]; }),
         "/expressions/../x");
  refuse(edited([](auto& j) { j["expressions"]["joy"]["shape"][0] = {1, 2}; }),
         "/expressions/joy/shape/0");
  refuse(edited([](auto& j) { j["captured"] = 5; }), "/captured");
  auto garbage = parse_profile("{\"version\": 1,", "p.json");
  ASSERT_FALSE(garbage.ok());
  EXPECT_NE(garbage.error().message.find("not valid JSON"), std::string::npos);
}

TEST(Profile, SaveReplacesAtomicallyAndLeavesNothingElse) {
  TempDir d;
  const fs::path path = d.path / "sub/profile.json";  // the folder is created
  UserProfile p = sample_profile();
  ASSERT_TRUE(save_profile(p, path).ok());
  EXPECT_EQ(read(path), serialize_profile(p));
  p.captured = "2026-12-22T08:00:00Z";
  ASSERT_TRUE(save_profile(p, path).ok());
  auto back = load_profile(path);
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->captured, "2026-12-22T08:00:00Z");
  int files = 0;
  for (const auto& e : fs::directory_iterator(path.parent_path())) files += e.exists();
  EXPECT_EQ(files, 1) << "no temporary file is left beside the profile";
  ASSERT_TRUE(remove_profile(path).ok());
  EXPECT_FALSE(fs::exists(path));
  EXPECT_TRUE(remove_profile(path).ok()) << "nothing to remove is no error";
  auto missing = load_profile(path);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, Errc::kNotFound);
}

// Never renamed onto, nor removed: a folder, a link, a device (as root, a rename would
// replace /dev/null).
TEST(Profile, RefusesAnythingButARegularFile) {
  TempDir d;
  const UserProfile p = sample_profile();
  const fs::path folder = d.path / "folder.json";
  fs::create_directory(folder);
  const fs::path target = d.path / "target";
  { std::ofstream(target) << "mine"; }
  const fs::path link = d.path / "link.json";
  fs::create_symlink(target, link);
  for (const fs::path& bad : {folder, link, fs::path("/dev/null")}) {
    auto saved = save_profile(p, bad);
    ASSERT_FALSE(saved.ok()) << bad;
    EXPECT_NE(saved.error().message.find(bad.string() + ": is "), std::string::npos)
        << saved.error().message;
    EXPECT_FALSE(remove_profile(bad).ok()) << bad;
    EXPECT_FALSE(load_profile(bad).ok()) << bad;
  }
  EXPECT_TRUE(fs::is_directory(folder));
  EXPECT_TRUE(fs::is_symlink(link));
  EXPECT_EQ(read(target), "mine");
  struct stat st {};
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  int files = 0;
  for (const auto& e : fs::directory_iterator(d.path)) files += !e.path().empty();
  EXPECT_EQ(files, 3) << "no temporary file is left";
}

TEST(Profile, DefaultPathFollowsXdgDataHome) {
  const char* old = std::getenv("XDG_DATA_HOME");
  const std::string saved = old ? old : "";
  ::setenv("XDG_DATA_HOME", "/somewhere", 1);
  EXPECT_EQ(default_profile_path(), fs::path("/somewhere/guise/profile.json"));
  ::unsetenv("XDG_DATA_HOME");
  EXPECT_EQ(default_profile_path().filename(), "profile.json");
  EXPECT_NE(default_profile_path().string().find(".local/share/guise/"), std::string::npos);
  if (old) ::setenv("XDG_DATA_HOME", saved.c_str(), 1);
}

TEST(Profile, UtcNowIsIso8601) {
  const std::string t = utc_now();
  ASSERT_EQ(t.size(), 20u) << t;
  EXPECT_EQ(t[4], '-');
  EXPECT_EQ(t[10], 'T');
  EXPECT_EQ(t.back(), 'Z');
}

}  // namespace
}  // namespace guise::pipeline
