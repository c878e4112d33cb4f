#include "avatar/package.hpp"

#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "avatar/image_file.hpp"
#include "avatar/import.hpp"
#include "avatar/load.hpp"
#include "track/aligner.hpp"
#include "support/data.hpp"

namespace guise::avatar {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Every file under \p dir with its size and modification time: "nothing on disk changed".
std::vector<std::string> snapshot(const fs::path& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::exists(dir, ec)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    std::string s = e.path().string();
    if (e.is_regular_file()) {
      s += ":" + std::to_string(e.file_size()) + ":" +
           std::to_string(e.last_write_time().time_since_epoch().count());
    }
    out.push_back(s);
  }
  std::sort(out.begin(), out.end());
  return out;
}

struct PackageTest : ::testing::Test {
  fs::path dir = guise::test::temp_dir("avatar-pkg");
  Avatar cartoon = *make_builtin_avatar("cartoon", 256);
  void TearDown() override { fs::remove_all(dir); }

  // A package folder with avatar.json made from \p j (and the cartoon's image).
  fs::path write(const json& j, const std::string& name = "p") {
    const fs::path p = dir / name;
    fs::create_directories(p);
    cv::imwrite((p / "image.png").string(), cartoon.image);
    std::ofstream(p / "avatar.json") << j.dump();
    return p;
  }
  json good() { return json::parse(package_json(cartoon, "image.png")); }
  std::string load_error(const json& j) {
    auto r = load_package(write(j));
    EXPECT_FALSE(r.ok());
    return r.ok() ? "" : r.error().message;
  }
};

TEST_F(PackageTest, SavedPackageLoadsBackUnchanged) {
  cartoon.author = "guise";
  cartoon.licence = "CC0-1.0";
  cartoon.background = BackgroundMode::kColour;
  cartoon.background_colour = cv::Scalar(10, 20, 30);
  Keyframe k{"joy", cartoon.landmarks};
  k.landmarks(48, 1) -= 3;
  cartoon.keyframes.push_back(k);  // a second joy beside the built-in one: refused
  auto twice = save_package(cartoon, dir / "avatars", "toon");
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.error().message.find("two keyframes are named 'joy'"), std::string::npos)
      << twice.error().message;
  cartoon.keyframes = {k};
  cartoon.keyframes[0].name = "joy/../x";  // the one name rule of keyframes and expressions
  auto badly = save_package(cartoon, dir / "avatars", "toon");
  ASSERT_FALSE(badly.ok());
  EXPECT_NE(badly.error().message.find("keyframe name 'joy/../x'"), std::string::npos)
      << badly.error().message;
  cartoon.keyframes[0].name = "joy";
  auto saved = save_package(cartoon, dir / "avatars", "toon");
  ASSERT_TRUE(saved.ok()) << saved.error().message;
  auto a = load_avatar("toon", dir / "avatars");
  ASSERT_TRUE(a.ok()) << a.error().message;
  EXPECT_EQ(a->name, "cartoon");
  EXPECT_EQ(a->author, "guise");
  EXPECT_EQ(a->landmarks, cartoon.landmarks);
  EXPECT_EQ(a->pupils[1].centre, cartoon.pupils[1].centre);
  EXPECT_EQ(a->background, BackgroundMode::kColour);
  EXPECT_EQ(a->background_colour, cartoon.background_colour);
  ASSERT_EQ(a->keyframes.size(), 1u);
  EXPECT_EQ(a->keyframes[0].landmarks, k.landmarks);
  EXPECT_EQ(cv::norm(a->image, cartoon.image, cv::NORM_INF), 0);  // PNG is lossless
  // By path too.
  EXPECT_TRUE(load_avatar((dir / "avatars" / "toon").string(), "").ok());
  // No temporary folder is left behind.
  for (const auto& e : fs::directory_iterator(dir / "avatars")) EXPECT_EQ(e.path().filename(), "toon");
}

TEST_F(PackageTest, SaveRefusesToOverwriteAndChangesNothing) {
  ASSERT_TRUE(save_package(cartoon, dir, "toon").ok());
  const auto before = snapshot(dir);
  auto again = save_package(cartoon, dir, "toon");
  ASSERT_FALSE(again.ok());
  EXPECT_NE(again.error().message.find("already exists"), std::string::npos);
  EXPECT_EQ(snapshot(dir), before);
  Avatar bad = cartoon;
  bad.landmarks(20, 0) = 1e6f;
  auto r = save_package(bad, dir, "toon", true);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("/landmarks/20"), std::string::npos);
  EXPECT_EQ(snapshot(dir), before);
  EXPECT_FALSE(save_package(cartoon, dir, "../evil").ok());
  EXPECT_FALSE(save_package(bad, dir / "new-folder", "x").ok());
  EXPECT_FALSE(fs::exists(dir / "new-folder"));
  // Overwrite replaces the package with a complete one.
  Avatar other = cartoon;
  other.name = "other";
  ASSERT_TRUE(save_package(other, dir, "toon", true).ok());
  EXPECT_EQ(load_package(dir / "toon")->name, "other");
}

TEST_F(PackageTest, MissingFieldsNameTheJsonPath) {
  for (const char* key : {"version", "name", "image", "landmarks"}) {
    json j = good();
    j.erase(key);
    const std::string msg = load_error(j);
    EXPECT_NE(msg.find(std::string("/") + key), std::string::npos) << msg;
    EXPECT_NE(msg.find("avatar.json"), std::string::npos) << msg;
  }
}

TEST_F(PackageTest, WrongPointCount) {
  json j = good();
  j["landmarks"].erase(j["landmarks"].size() - 1);
  const std::string msg = load_error(j);
  EXPECT_NE(msg.find("/landmarks: expected 68 points"), std::string::npos) << msg;
  EXPECT_NE(msg.find("found 67"), std::string::npos) << msg;
}

TEST_F(PackageTest, PointOutsideTheImage) {
  json j = good();
  j["landmarks"][12] = json::array({300.0, 10.0});
  const std::string msg = load_error(j);
  EXPECT_NE(msg.find("/landmarks/12: point (300, 10) is outside the 256x256 image"), std::string::npos) << msg;
}

TEST_F(PackageTest, NanAndNonNumbers) {
  json j = good();
  j["landmarks"][12] = json::array({"NaN", 10.0});
  EXPECT_NE(load_error(j).find("/landmarks/12: expected [x, y] numbers"), std::string::npos);
  // A literal NaN is not JSON at all.
  const fs::path p = write(good());
  std::string text = good().dump();
  text.replace(text.find("[[") + 2, 1, "NaN, ");
  std::ofstream(p / "avatar.json") << text;
  auto r = load_package(p);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("not valid JSON"), std::string::npos) << r.error().message;
  // Overflowing numbers are not finite either.
  std::string big = good().dump();
  big.replace(big.find("[[") + 2, 1, "1e999");
  std::ofstream(p / "avatar.json") << big;
  EXPECT_FALSE(load_package(p).ok());
}

TEST_F(PackageTest, CollinearAnnotationIsDegenerate) {
  json j = good();
  for (int i = 0; i < 68; ++i) j["landmarks"][i] = json::array({10.0 + 3 * i, 20.0 + 0.5 * i});
  const std::string msg = load_error(j);
  EXPECT_NE(msg.find("degenerate"), std::string::npos) << msg;
}

TEST_F(PackageTest, UnreadableImageNamesTheFile) {
  const fs::path p = write(good());
  std::ofstream(p / "image.png") << "not a png";
  auto r = load_package(p);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find((p / "image.png").string()), std::string::npos) << r.error().message;
  json j = good();
  j["image"] = "../../etc/passwd";
  EXPECT_NE(load_error(j).find("/image"), std::string::npos);
}

// The header of a PNG of \p w x \p h pixels, and nothing else: enough to say its size,
// never decoded.
void write_png_header(const fs::path& p, std::uint32_t w, std::uint32_t h) {
  const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  unsigned char ihdr[25] = {0, 0, 0, 13, 'I', 'H', 'D', 'R'};
  for (int k = 0; k < 4; ++k) {
    ihdr[8 + k] = static_cast<unsigned char>(w >> (24 - 8 * k));
    ihdr[12 + k] = static_cast<unsigned char>(h >> (24 - 8 * k));
  }
  ihdr[16] = 8;  // depth
  ihdr[17] = 2;  // colour type: RGB
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(sig), 8);
  out.write(reinterpret_cast<const char*>(ihdr), 25);
}

// A 20000x20000 picture is refused from its header: not decoded (1.2 GB as BGR), at once.
TEST_F(PackageTest, AHugeImageIsRefusedBeforeItIsDecoded) {
  const fs::path p = write(good());
  write_png_header(p / "image.png", 20000, 20000);
  auto r = load_package(p);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("20000x20000"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("/image"), std::string::npos) << r.error().message;
  EXPECT_EQ(image_file_size(p / "image.png").value(), cv::Size(20000, 20000));
  auto a = import_avatar(p / "image.png", {}, *track::Aligner::load().value());
  ASSERT_FALSE(a.ok()) << "a plain image path too";
  EXPECT_NE(a.error().message.find("20000x20000"), std::string::npos) << a.error().message;
}

// A package's image may not leave its folder through a symlink, nor name a NUL.
TEST_F(PackageTest, AnImageOutsideTheFolderIsRefusedThroughASymlink) {
  json without_matte = good();
  without_matte.erase("matte");  // write() writes the image only
  const fs::path p = write(without_matte);
  cv::imwrite((dir / "outside.png").string(), cartoon.image);
  fs::remove(p / "image.png");
  fs::create_symlink(dir / "outside.png", p / "image.png");
  auto r = load_package(p);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("outside the package folder"), std::string::npos)
      << r.error().message;
  // A symlink inside the folder is fine.
  fs::remove(p / "image.png");
  fs::copy_file(dir / "outside.png", p / "real.png");
  fs::create_symlink("real.png", p / "image.png");
  auto inside = load_package(p);
  EXPECT_TRUE(inside.ok()) << inside.error().message;
  json j = good();
  j["image"] = std::string("image.png\0../x", 15);
  EXPECT_NE(load_error(j).find("/image"), std::string::npos);
}

TEST_F(PackageTest, PupilsBackgroundAndKeyframesAreChecked) {
  json j = good();
  j["pupils"]["left"].erase("radius");
  EXPECT_NE(load_error(j).find("/pupils/left/radius"), std::string::npos);
  j = good();
  j["background"] = {{"mode", "sparkles"}};
  EXPECT_NE(load_error(j).find("/background/mode"), std::string::npos);
  j = good();
  j["background"] = {{"mode", "colour"}, {"colour", json::array({1, 2, 300})}};
  EXPECT_NE(load_error(j).find("/background/colour/2"), std::string::npos);
  j = good();
  j["keyframes"]["joy"] = json::array({json::array({1, 2})});
  EXPECT_NE(load_error(j).find("/keyframes/joy: expected 68 points"), std::string::npos);
  j = good();
  j["keyframes"]["big smile"] = good()["landmarks"];
  EXPECT_NE(load_error(j).find("/keyframes/big smile: a keyframe name is 1-64 letters"),
            std::string::npos) << load_error(j);
  j = good();
  j["version"] = 2;
  EXPECT_NE(load_error(j).find("/version: unsupported version 2"), std::string::npos);
}

}  // namespace
}  // namespace guise::avatar
