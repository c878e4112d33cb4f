// The MPEG-4 facial animation parameters (ISO/IEC 14496-2 Annex C) over the iBUG-68
// points, the generic basis built from them (eq. 4, 20) and the six expression profiles
// of the default synthesis. The table and the profile values are documented, with their
// reasons, in docs/transfer.md.
#include "transfer/fap.hpp"

#include <cmath>

#include <Eigen/Dense>

namespace guise::transfer {
namespace {

using track::Shape3D;

// Model axes: x image right (the subject's left), y down, z away from the camera.
const Eigen::Vector3f kUp(0, -1, 0), kDown(0, 1, 0);
const Eigen::Vector3f kSubjectLeft(1, 0, 0), kSubjectRight(-1, 0, 0);

// Points of the jaw and the lower lip that follow the chin (feature point 2.1).
constexpr std::array<FapPoint, 17> kJaw = {{{8, 1.f}, {7, .9f}, {9, .9f}, {6, .7f}, {10, .7f},
                                           {5, .45f}, {11, .45f}, {4, .2f}, {12, .2f},
                                           {57, 1.f}, {56, .85f}, {58, .85f}, {55, .6f},
                                           {59, .6f}, {66, 1.f}, {65, .85f}, {67, .85f}}};

std::array<Fap, kBasisModes> make_table() {
  using U = FapUnit;
  using B = Block;
  return {{
      // Eyes: upper lids (3.1, 3.2) close downwards, lower lids (3.3, 3.4) upwards.
      {19, "close_t_l_eyelid", U::kIrisd, B::kEyes, kDown, {{{43, 1}, {44, 1}}}},
      {20, "close_t_r_eyelid", U::kIrisd, B::kEyes, kDown, {{{37, 1}, {38, 1}}}},
      {21, "close_b_l_eyelid", U::kIrisd, B::kEyes, kUp, {{{46, 1}, {47, 1}}}},
      {22, "close_b_r_eyelid", U::kIrisd, B::kEyes, kUp, {{{40, 1}, {41, 1}}}},
      // Eyebrows: inner (4.1, 4.2), middle (4.3, 4.4), outer (4.5, 4.6); squeeze pulls the
      // inner brow towards the midline.
      {31, "raise_l_i_eyebrow", U::kEns, B::kEyebrows, kUp, {{{22, 1}, {23, .5f}}}},
      {32, "raise_r_i_eyebrow", U::kEns, B::kEyebrows, kUp, {{{21, 1}, {20, .5f}}}},
      {33, "raise_l_m_eyebrow", U::kEns, B::kEyebrows, kUp, {{{24, 1}, {23, .5f}, {25, .5f}}}},
      {34, "raise_r_m_eyebrow", U::kEns, B::kEyebrows, kUp, {{{19, 1}, {20, .5f}, {18, .5f}}}},
      {35, "raise_l_o_eyebrow", U::kEns, B::kEyebrows, kUp, {{{26, 1}, {25, .5f}}}},
      {36, "raise_r_o_eyebrow", U::kEns, B::kEyebrows, kUp, {{{17, 1}, {18, .5f}}}},
      {37, "squeeze_l_eyebrow", U::kEs, B::kEyebrows, kSubjectRight,
       {{{22, 1}, {23, .6f}, {24, .3f}}}},
      {38, "squeeze_r_eyebrow", U::kEs, B::kEyebrows, kSubjectLeft,
       {{{21, 1}, {20, .6f}, {19, .3f}}}},
      // Mouth and jaw, inner lip (group 2).
      {3, "open_jaw", U::kMns, B::kMouth, kDown, kJaw},
      {4, "lower_t_midlip", U::kMns, B::kMouth, kDown, {{{62, 1}, {61, .6f}, {63, .6f}}}},
      {5, "raise_b_midlip", U::kMns, B::kMouth, kUp, {{{66, 1}, {65, .6f}, {67, .6f}}}},
      {6, "stretch_l_cornerlip", U::kMw, B::kMouth, kSubjectLeft,
       {{{64, 1}, {63, .3f}, {65, .3f}}}},
      {7, "stretch_r_cornerlip", U::kMw, B::kMouth, kSubjectRight,
       {{{60, 1}, {61, .3f}, {67, .3f}}}},
      {8, "lower_t_lip_lm", U::kMns, B::kMouth, kDown, {{{63, 1}}}},
      {9, "lower_t_lip_rm", U::kMns, B::kMouth, kDown, {{{61, 1}}}},
      {10, "raise_b_lip_lm", U::kMns, B::kMouth, kUp, {{{65, 1}}}},
      {11, "raise_b_lip_rm", U::kMns, B::kMouth, kUp, {{{67, 1}}}},
      {12, "raise_l_cornerlip", U::kMns, B::kMouth, kUp, {{{64, 1}}}},
      {13, "raise_r_cornerlip", U::kMns, B::kMouth, kUp, {{{60, 1}}}},
      {15, "shift_jaw", U::kMw, B::kMouth, kSubjectRight, kJaw},
      {18, "depress_chin", U::kMns, B::kMouth, kUp,
       {{{8, 1}, {7, .5f}, {9, .5f}, {57, .5f}, {66, .3f}}}},
      // Outer lip (group 8).
      {51, "lower_t_midlip_o", U::kMns, B::kMouth, kDown, {{{51, 1}, {50, .6f}, {52, .6f}}}},
      {52, "raise_b_midlip_o", U::kMns, B::kMouth, kUp, {{{57, 1}, {56, .6f}, {58, .6f}}}},
      {53, "stretch_l_cornerlip_o", U::kMw, B::kMouth, kSubjectLeft,
       {{{54, 1}, {53, .3f}, {55, .3f}}}},
      {54, "stretch_r_cornerlip_o", U::kMw, B::kMouth, kSubjectRight,
       {{{48, 1}, {49, .3f}, {59, .3f}}}},
      {55, "lower_t_lip_lm_o", U::kMns, B::kMouth, kDown, {{{52, 1}, {53, .5f}}}},
      {56, "lower_t_lip_rm_o", U::kMns, B::kMouth, kDown, {{{50, 1}, {49, .5f}}}},
      {57, "raise_b_lip_lm_o", U::kMns, B::kMouth, kUp, {{{56, 1}, {55, .5f}}}},
      {58, "raise_b_lip_rm_o", U::kMns, B::kMouth, kUp, {{{58, 1}, {59, .5f}}}},
      {59, "raise_l_cornerlip_o", U::kMns, B::kMouth, kUp, {{{54, 1}, {53, .3f}, {55, .3f}}}},
      {60, "raise_r_cornerlip_o", U::kMns, B::kMouth, kUp, {{{48, 1}, {49, .3f}, {59, .3f}}}},
  }};
}

const std::array<Fap, kBasisModes>& table() {
  static const std::array<Fap, kBasisModes> t = make_table();
  return t;
}

float unit_value(const FapUnits& u, FapUnit unit) {
  switch (unit) {
    case FapUnit::kEs: return u.es;
    case FapUnit::kEns: return u.ens;
    case FapUnit::kMns: return u.mns;
    case FapUnit::kMw: return u.mw;
    case FapUnit::kIrisd: return u.irisd;
  }
  return 0.f;
}

Eigen::RowVector3f mean_of(const Shape3D& s, std::initializer_list<int> idx) {
  Eigen::RowVector3f m = Eigen::RowVector3f::Zero();
  for (int i : idx) m += s.row(i);
  return m / static_cast<float>(idx.size());
}

Basis make_basis() {
  // Modified Gram-Schmidt in double, block by block in table order, so mode k keeps the
  // meaning of FAP k (its component orthogonal to the earlier FAPs of its block).
  Eigen::Matrix<double, kShapeDim, kBasisModes> phi;
  const FapUnits ones{1, 1, 1, 1, 1};
  for (int k = 0; k < kBasisModes; ++k) {
    Eigen::Matrix<double, kShapeDim, 1> v = vectorize(fap_field(k, ones)).cast<double>();
    for (int j = 0; j < k; ++j) {
      if (table()[j].block != table()[k].block) continue;
      v -= phi.col(j).dot(v) * phi.col(j);
    }
    phi.col(k) = v / v.norm();
  }
  return phi.cast<float>();
}

// Expression profiles: FAP values in FAP units (docs/transfer.md gives the reasons).
struct ProfileEntry { int fap; float value; };

std::array<float, kBasisModes> make_profile(std::initializer_list<ProfileEntry> entries) {
  std::array<float, kBasisModes> p{};
  for (const auto& e : entries) {
    for (int k = 0; k < kBasisModes; ++k) {
      if (table()[k].number == e.fap) p[k] = e.value;
    }
  }
  return p;
}

const std::array<std::array<float, kBasisModes>, 6>& profiles() {
  static const std::array<std::array<float, kBasisModes>, 6> p = {
      // anger: inner brows lowered and drawn together, lids tensed, lips pressed
      make_profile({{31, -120}, {32, -120}, {33, -80}, {34, -80}, {35, -20}, {36, -20},
                    {37, 70}, {38, 70}, {19, -60}, {20, -60}, {21, 150}, {22, 150},
                    {4, 60}, {5, 60}, {51, 50}, {52, 60}, {53, -60}, {54, -60}}),
      // disgust: upper lip raised, lower lids up, brows lowered
      make_profile({{31, -80}, {32, -80}, {37, 50}, {38, 50}, {21, 150}, {22, 150},
                    {51, -220}, {55, -250}, {56, -250}, {4, -150}, {8, -170}, {9, -170},
                    {59, -80}, {60, -80}, {52, -50}, {3, 60}}),
      // fear: brows raised and drawn together, upper lids raised, mouth stretched
      make_profile({{31, 200}, {32, 200}, {33, 100}, {34, 100}, {35, 30}, {36, 30},
                    {37, 60}, {38, 60}, {19, -180}, {20, -180}, {21, 80}, {22, 80},
                    {3, 150}, {6, 120}, {7, 120}, {53, 120}, {54, 120}, {59, -60}, {60, -60}}),
      // joy: lip corners pulled back and up, cheeks raise the lower lids
      make_profile({{3, 80}, {6, 130}, {7, 130}, {53, 130}, {54, 130}, {12, 150}, {13, 150},
                    {59, 170}, {60, 170}, {21, 200}, {22, 200}, {19, 60}, {20, 60},
                    {51, -40}}),
      // sadness: inner brows up, upper lids lowered, lip corners down
      make_profile({{31, 150}, {32, 150}, {33, 40}, {34, 40}, {35, -40}, {36, -40},
                    {37, 40}, {38, 40}, {19, 200}, {20, 200}, {59, -160}, {60, -160},
                    {12, -120}, {13, -120}, {52, 80}}),
      // surprise: brows raised, upper lids wide open, jaw dropped
      make_profile({{31, 200}, {32, 200}, {33, 250}, {34, 250}, {35, 200}, {36, 200},
                    {19, -220}, {20, -220}, {3, 500}, {6, -50}, {7, -50}, {53, -50},
                    {54, -50}}),
  };
  return p;
}

}  // namespace

std::span<const Fap> fap_table() { return table(); }

FapUnits measure_fap_units(const Shape3D& n) {
  const Eigen::RowVector3f eye_r = mean_of(n, {36, 37, 38, 39, 40, 41});
  const Eigen::RowVector3f eye_l = mean_of(n, {42, 43, 44, 45, 46, 47});
  FapUnits u;
  u.es = (eye_l - eye_r).norm() / 1024.f;
  using namespace landmark;
  u.ens = std::abs(n(kNoseBase, 1) - 0.5f * (eye_l.y() + eye_r.y())) / 1024.f;
  u.mns = std::abs(n(kInnerTop, 1) - n(kNoseBase, 1)) / 1024.f;
  u.mw = (n.row(kMouthLeft) - n.row(kMouthRight)).norm() / 1024.f;
  const float lid_l = mean_of(n, {46, 47}).y() - mean_of(n, {43, 44}).y();
  const float lid_r = mean_of(n, {40, 41}).y() - mean_of(n, {37, 38}).y();
  u.irisd = std::abs(0.5f * (lid_l + lid_r)) / 1024.f;
  return u;
}

Shape3D fap_field(int k, const FapUnits& units) {
  const Fap& f = table()[k];
  const float scale = unit_value(units, f.unit);
  Shape3D d = Shape3D::Zero();
  for (const FapPoint& p : f.points) {
    if (p.weight == 0.f) continue;
    d.row(p.index) += (p.weight * scale) * f.direction.transpose();
  }
  return d;
}

const Basis& generic_basis() {
  static const Basis b = make_basis();
  return b;
}

const std::array<float, kBasisModes>& expression_profile(int e) { return profiles()[e]; }

Shape3D synthesize_profile(const Shape3D& neutral, int e) {
  const FapUnits u = measure_fap_units(neutral);
  Shape3D s = neutral;
  const auto& p = profiles()[e];
  for (int k = 0; k < kBasisModes; ++k) {
    if (p[k] != 0.f) s += p[k] * fap_field(k, u);
  }
  return s;
}

ShapeVec vectorize(const Shape3D& s) {
  ShapeVec v;
  for (int i = 0; i < track::kNumPoints; ++i) v.segment<3>(3 * i) = s.row(i).transpose();
  return v;
}

Shape3D unvectorize(const ShapeVec& v) {
  Shape3D s;
  for (int i = 0; i < track::kNumPoints; ++i) s.row(i) = v.segment<3>(3 * i).transpose();
  return s;
}

}  // namespace guise::transfer
