#include "transfer/synthesis.hpp"

#include <cstdio>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "transfer_support.hpp"

namespace guise::transfer {
namespace {

namespace fs = std::filesystem;

void write_pts(const fs::path& p, const track::Shape2D& s) {
  std::ofstream out(p);
  out << "version: 1\nn_points: 68\n{\n";
  char buf[64];
  for (int i = 0; i < 68; ++i) {
    std::snprintf(buf, sizeof buf, "%.4f %.4f\n", s(i, 0) + 1.f, s(i, 1) + 1.f);  // 1-based
    out << buf;
  }
  out << "}\n";
}

// A synthetic subject: the model mean with random proportions (eye spacing, mouth width,
// lower-face length, overall size and position), and its expressions from the MPEG-4
// profiles, which scale with the subject's own FAP units.
track::Shape3D random_face(std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  track::Shape3D f = test::model().mean;
  const float eye = 1.f + 0.12f * u(rng), mouth = 1.f + 0.2f * u(rng), lower = 6.f * u(rng);
  for (int i = 36; i < 48; ++i) f(i, 0) *= eye;
  for (int i = 48; i < 68; ++i) {
    f(i, 0) *= mouth;
    f(i, 1) += lower;
  }
  for (int i = 4; i < 13; ++i) f(i, 1) += lower;
  return f;
}

track::Shape2D image_of(const track::Shape3D& s, float scale, float tx, float ty) {
  track::Shape2D p;
  for (int i = 0; i < 68; ++i) p.row(i) << scale * s(i, 0) + tx, scale * s(i, 1) + ty;
  return p;
}

fs::path make_database(int subjects, unsigned seed) {
  const fs::path dir = guise::test::temp_dir("expr-db");
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (int s = 0; s < subjects; ++s) {
    const fs::path sd = dir / ("subject" + std::to_string(100 + s));
    fs::create_directories(sd);
    const track::Shape3D f = random_face(rng);
    const float scale = 2.f + 2.f * u(rng), tx = 200 + 100 * u(rng), ty = 220 + 60 * u(rng);
    write_pts(sd / "neutral.pts", image_of(f, scale, tx, ty));
    for (int e = 0; e < 6; ++e) {
      write_pts(sd / (std::string(kExpressions[e]) + ".pts"),
                image_of(synthesize_profile(f, e), scale, tx, ty));
    }
  }
  return dir;
}

double rms(const track::Shape3D& a, const track::Shape3D& b) {
  return std::sqrt((a - b).leftCols<2>().squaredNorm() / 68.0);
}

TEST(KrrSynthesis, LearnsFaceDependentExpressionsFromASmallDatabase) {
  const fs::path db = make_database(16, 21);
  auto subjects = read_expression_database(db);
  ASSERT_TRUE(subjects.ok()) << subjects.error().message;
  ASSERT_EQ(subjects->size(), 16u);
  auto m = KrrSynthesis::train(*subjects);
  ASSERT_TRUE(m.ok()) << m.error().message;

  // Held-out faces: the regression beats the mean displacement (which ignores the face).
  std::mt19937 rng(99);
  double krr = 0, base = 0;
  for (int t = 0; t < 10; ++t) {
    const track::Shape3D f = random_face(rng);
    for (int e = 0; e < 6; ++e) {
      const track::Shape3D truth = synthesize_profile(f, e);
      krr += rms(m->synthesize(f, e), truth);
      // The mean displacement of the training set, mapped onto this face's frame.
      const track::Shape3D mean_face = synthesize_profile(test::model().mean, e);
      track::Shape3D mean_pred = f;
      mean_pred += mean_face - test::model().mean;
      base += rms(mean_pred, truth);
    }
  }
  EXPECT_LT(krr, 0.6 * base) << "krr " << krr << " baseline " << base;
  for (int e = 0; e < 6; ++e) EXPECT_GT(m->width(e), 0);

  // The text form gives the same synthesis back, bit for bit.
  auto again = KrrSynthesis::parse(m->serialize(), "test");
  ASSERT_TRUE(again.ok()) << again.error().message;
  const track::Shape3D f = random_face(rng);
  for (int e = 0; e < 6; ++e) EXPECT_EQ(again->synthesize(f, e), m->synthesize(f, e));
  EXPECT_EQ(again->serialize(), m->serialize());
  fs::remove_all(db);
}

TEST(KrrSynthesis, MissingExpressionFileIsNamed) {
  const fs::path db = make_database(3, 5);
  fs::remove(db / "subject101" / "fear.pts");
  auto subjects = read_expression_database(db);
  ASSERT_FALSE(subjects.ok());
  EXPECT_NE(subjects.error().message.find("subject101"), std::string::npos);
  EXPECT_NE(subjects.error().message.find("fear.pts"), std::string::npos);
  fs::remove_all(db);
}

TEST(KrrSynthesis, CorruptModelFileNamesTheLine) {
  auto m = KrrSynthesis::parse("guise-expression-krr 1\nsubjects 2\n", "model.txt");
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("model.txt:2"), std::string::npos);
}

}  // namespace
}  // namespace guise::transfer
