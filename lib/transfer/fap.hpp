#pragma once

#include <array>
#include <span>
#include <string_view>

#include <Eigen/Core>

#include "core/expressions.hpp"
#include "track/face_state.hpp"

namespace guise::transfer {

/// \brief Modes of the generic expression basis Phi (eq. 4, 20): one per FAP of fap_table().
inline constexpr int kBasisModes = 35;
/// \brief Length of a vectorised 68x3 shape (x0, y0, z0, x1, ...).
inline constexpr int kShapeDim = 3 * track::kNumPoints;

/// \brief The generic basis, kShapeDim x kBasisModes, orthonormal columns.
using Basis = Eigen::Matrix<float, kShapeDim, kBasisModes>;
/// \brief Coefficients of a deformation in the basis (p of eq. 4).
using Coeffs = Eigen::Matrix<float, kBasisModes, 1>;
/// \brief A vectorised 68x3 shape or deformation.
using ShapeVec = Eigen::Matrix<float, kShapeDim, 1>;

/// \brief The face animation parameter units of MPEG-4 (ISO/IEC 14496-2), measured on a
/// neutral face; each is the distance / 1024, so a FAP value of 1024 moves a point by the
/// whole distance.
struct FapUnits {
  float es = 0;     ///< eye separation: pupil to pupil
  float ens = 0;    ///< eye-nose separation: pupil line to the nose base (point 33)
  float mns = 0;    ///< mouth-nose separation: nose base to the upper inner lip (62)
  float mw = 0;     ///< mouth width: outer corners 48-54
  float irisd = 0;  ///< iris diameter: upper to lower lid at neutral
};

/// \brief The face block a FAP (and its basis mode) belongs to (eq. 20).
enum class Block { kEyes, kEyebrows, kMouth };

/// \brief Which FAP unit a FAP is measured in.
enum class FapUnit { kEs, kEns, kMns, kMw, kIrisd };

/// \brief One iBUG point moved by a FAP, with the fraction of the FAP's displacement.
struct FapPoint {
  int index;
  float weight;
};

/// \brief One MPEG-4 facial animation parameter over the 68 iBUG points: the points it
/// moves (its feature point and the neighbours that follow it), the direction of a
/// positive value (model axes: x image right = the subject's left, y down, z away), and
/// its unit. docs/transfer.md lists the table with the standard's definitions.
struct Fap {
  int number;              ///< the FAP number in ISO/IEC 14496-2
  std::string_view name;   ///< the standard's name
  FapUnit unit;
  Block block;
  Eigen::Vector3f direction;
  std::array<FapPoint, 17> points;  ///< unused entries have weight 0
};

/// \brief The FAPs the basis uses, in mode order (eyes, eyebrows, mouth/jaw).
std::span<const Fap> fap_table();

/// \brief The FAP units of \p neutral (68x3, model frame of the tracker's shape model).
FapUnits measure_fap_units(const track::Shape3D& neutral);

/// \brief The displacement field (68x3) of FAP mode \p k at value 1 on a face with units
/// \p units.
track::Shape3D fap_field(int k, const FapUnits& units);

/// \brief Phi of eq. 20: the FAP fields Gram-Schmidt orthonormalised within each block
/// (blocks have disjoint point support, so Phi is block-diagonal and orthonormal).
/// Constant: the FAP directions do not depend on the face.
const Basis& generic_basis();

/// \brief The six basic expressions of the synthesis, in this order.
inline constexpr std::array<std::string_view, 6> kExpressions = kBasicExpressions;

/// \brief FAP values (in FAP units) of expression \p e (index into kExpressions), one per
/// basis mode: the expression profiles documented in docs/transfer.md.
const std::array<float, kBasisModes>& expression_profile(int e);

/// \brief M_e of eq. 8 by the MPEG-4 profile: \p neutral plus expression \p e's FAPs
/// scaled by the face's own FAP units.
track::Shape3D synthesize_profile(const track::Shape3D& neutral, int e);

/// \brief Vectorises a 68x3 shape (row-major: x0 y0 z0 x1 ...) and back.
ShapeVec vectorize(const track::Shape3D& s);
track::Shape3D unvectorize(const ShapeVec& v);

}  // namespace guise::transfer
