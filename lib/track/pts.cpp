#include "track/pts.hpp"

#include <cctype>
#include <charconv>
#include <fstream>
#include <sstream>
#include <string>

namespace guise::track {

Result<Shape2D> read_pts(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return make_error(Errc::kNotFound, "cannot open landmark file " + path.string());
  }
  std::stringstream text;
  text << in.rdbuf();
  return parse_pts(text.str(), path.string());
}

Result<Shape2D> parse_pts(std::string_view text, const std::string& origin) {
  std::istringstream in{std::string(text)};
  std::string line;
  int line_no = 0;
  int n_points = -1;
  bool in_block = false;
  int count = 0;
  Shape2D s = Shape2D::Zero();
  while (std::getline(in, line)) {
    ++line_no;
    if (line.rfind("n_points:", 0) == 0) {
      // Not std::stoi: it throws on "n_points: x" and on a number beyond int.
      std::size_t b = 9;
      while (b < line.size() && (line[b] == ' ' || line[b] == '\t')) ++b;
      std::size_t e = line.size();
      while (e > b && std::isspace(static_cast<unsigned char>(line[e - 1]))) --e;
      const auto [end, ec] = std::from_chars(line.data() + b, line.data() + e, n_points);
      if (ec != std::errc() || end != line.data() + e || b == e) {
        return make_error(Errc::kCorrupt, origin + ":" + std::to_string(line_no) +
                                              ": expected \"n_points: 68\", got \"" + line + "\"");
      }
      continue;
    }
    if (line.find('{') != std::string::npos) { in_block = true; continue; }
    if (line.find('}') != std::string::npos) break;
    if (!in_block) continue;
    std::istringstream ls(line);
    float x = 0, y = 0;
    if (!(ls >> x >> y)) {
      return make_error(Errc::kCorrupt, origin + ":" + std::to_string(line_no) +
                                            ": expected \"x y\", got \"" + line + "\"");
    }
    if (count >= kNumPoints) {
      return make_error(Errc::kCorrupt, origin + ":" + std::to_string(line_no) +
                                            ": more than 68 points (not an iBUG-68 file)");
    }
    s(count, 0) = x - 1.f;  // .pts is 1-based
    s(count, 1) = y - 1.f;
    ++count;
  }
  if (count != kNumPoints || (n_points != -1 && n_points != kNumPoints)) {
    return make_error(Errc::kCorrupt, origin + ": has " + std::to_string(count) +
                                          " points, expected 68 (iBUG-68 layout)");
  }
  return s;
}

float nme(const Shape2D& fitted, const Shape2D& truth) {
  const float iod = eye_distance(truth);
  return (fitted - truth).rowwise().norm().mean() / iod;
}

const std::array<int, kNumPoints>& mirror_permutation() {
  static const std::array<int, kNumPoints> perm = [] {
    std::array<int, kNumPoints> p{};
    for (int i = 0; i < kNumPoints; ++i) p[i] = i;
    auto pair = [&p](int a, int b) { p[a] = b; p[b] = a; };
    for (int i = 0; i <= 7; ++i) pair(i, 16 - i);          // jaw
    for (int i = 17; i <= 21; ++i) pair(i, 43 - i);        // brows 17-21 <-> 26-22
    pair(31, 35); pair(32, 34);                            // nostrils
    pair(36, 45); pair(37, 44); pair(38, 43); pair(39, 42); pair(40, 47); pair(41, 46);
    pair(48, 54); pair(49, 53); pair(50, 52); pair(55, 59); pair(56, 58);  // outer lips
    pair(60, 64); pair(61, 63); pair(65, 67);              // inner lips
    return p;
  }();
  return perm;
}

Shape2D mirror_shape(const Shape2D& s, int width) {
  const auto& perm = mirror_permutation();
  Shape2D m;
  for (int i = 0; i < kNumPoints; ++i) {
    m(perm[i], 0) = static_cast<float>(width - 1) - s(i, 0);
    m(perm[i], 1) = s(i, 1);
  }
  return m;
}

}  // namespace guise::track
