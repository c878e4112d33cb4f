#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/result.hpp"
#include "track/face_state.hpp"
#include "transfer/fap.hpp"

namespace guise::transfer {

/// \brief One subject of an expression database: the neutral shape and the six
/// expressions of kExpressions, 2D landmarks of frontal images.
struct SubjectShapes {
  std::string name;
  track::Shape2D neutral;
  std::array<track::Shape2D, 6> expressions;
};

/// \brief Reads a database folder: one sub-folder per subject holding neutral.pts and
/// anger/disgust/fear/joy/sadness/surprise.pts (iBUG .pts, 68 points). Subjects are read
/// in name order. Errors name the file and what is missing.
Result<std::vector<SubjectShapes>> read_expression_database(const std::filesystem::path& dir);

/// \brief Options of the kernel ridge regression training (eq. 8).
struct KrrOptions {
  /// Kernel widths tried, as multiples of the median distance between training neutrals.
  std::vector<double> width_factors = {0.25, 0.5, 1.0, 2.0, 4.0};
  /// Ridge constants tried (the kernel matrix has ones on its diagonal).
  std::vector<double> lambdas = {1e-3, 1e-2, 1e-1, 1.0};
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief M_e of eq. 8 as kernel ridge regression with a Gaussian kernel, one regressor per
/// expression, from the similarity-normalised neutral shape to the normalised expression
/// displacement. Kernel width and ridge constant per expression by leave-one-out cross
/// validation (closed form). Far from the training faces it falls back to the mean
/// displacement. Immutable once built; thread-safe to share.
class KrrSynthesis {
 public:
  /// \brief Trains from \p subjects (at least 3).
  static Result<KrrSynthesis> train(const std::vector<SubjectShapes>& subjects,
                                    const KrrOptions& options = {});
  /// \brief Expression \p e (index into kExpressions) of \p neutral (68x3, any
  /// similarity frame): its x, y move, depth is kept.
  track::Shape3D synthesize(const track::Shape3D& neutral, int e) const;

  /// \brief Text form (written by models/train_expression_synthesis) and back.
  std::string serialize() const;
  static Result<KrrSynthesis> parse(const std::string& text, const std::string& origin);
  static Result<KrrSynthesis> load(const std::filesystem::path& path);

  /// \brief Leave-one-out RMS error of expression \p e at the chosen width and ridge, in
  /// normalised units (RMS landmark radius = 1).
  double loo_rms(int e) const { return experts_[e].loo_rms; }
  double width(int e) const { return experts_[e].width; }
  double lambda(int e) const { return experts_[e].lambda; }

 private:
  struct Expert {
    double width = 1, lambda = 1, loo_rms = 0;
    Eigen::VectorXd mean;   // 136, mean normalised displacement
    Eigen::MatrixXd alpha;  // n x 136
  };
  Eigen::MatrixXd inputs_;  // n x 136 normalised neutrals
  std::array<Expert, 6> experts_;
};

/// \brief Shape normalisation used by KrrSynthesis: centroid to 0, RMS radius 1, eye line
/// horizontal. Returns the 136-vector and the similarity (scale, rotation, centroid).
Eigen::VectorXd normalise_shape2d(const Eigen::Matrix<double, kNumPoints, 2>& s, double& scale,
                                  Eigen::Matrix2d& rotation, Eigen::Vector2d& centroid);

}  // namespace guise::transfer
