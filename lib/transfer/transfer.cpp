#include "transfer/transfer.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/option_check.hpp"
#include "track/tracker.hpp"

namespace guise::transfer {

UserNeutral neutral_from(const track::FaceState& state) {
  UserNeutral n;
  n.pose = pose_of(state);
  n.shape = pose_normalise(state.points, state.shape3d, n.pose);
  return n;
}

Result<UserExpression> expression_from(const std::string& name, const track::FaceState& state) {
  if (!state.ok) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("expression '{}': the frame has no tracked face ({}); record it "
                                  "again", name, state.reason));
  }
  return UserExpression{name, neutral_from(state).shape};
}

Transfer::Transfer(track::ShapeModel model, TransferOptions options)
    : model_(std::move(model)), options_(std::move(options)) {
  phi_r_ = generic_basis();
}

Result<Transfer> Transfer::create(const std::filesystem::path& model_dir,
                                  TransferOptions options) {
  if (auto ok = options.validate(); !ok) return ok.error();
  const auto dir = model_dir.empty() ? track::default_model_dir() : model_dir;
  auto model = track::load_shape_model(dir / "shape_model.txt");
  if (!model) return model.error();
  return Transfer(std::move(*model), std::move(options));
}

track::Shape3D Transfer::synthesize(const track::Shape3D& neutral, int e) const {
  if (options_.synthesis) return options_.synthesis->synthesize(neutral, e);
  return synthesize_profile(neutral, e);
}

Result<void> Transfer::register_avatar(const avatar::Avatar& avatar) {
  auto lifted = lift(model_, avatar.landmarks, options_.lift);
  if (!lifted) {
    return make_error(lifted.error().code,
                      fmt::format("avatar '{}': {}", avatar.name, lifted.error().message));
  }
  const Basis& phi = generic_basis();
  const ShapeVec xbar = vectorize(lifted->shape);
  std::array<Coeffs, 6> q;
  for (int e = 0; e < 6; ++e) {
    q[e] = phi.transpose() * (vectorize(synthesize(lifted->shape, e)) - xbar);
  }
  std::vector<std::pair<std::string, Coeffs>> keys;
  for (const auto& k : avatar.keyframes) {
    if (!k.landmarks.allFinite()) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("avatar '{}': keyframe '{}' has non-finite landmarks",
                                    avatar.name, k.name));
    }
    const track::Shape3D xk = pose_normalise(k.landmarks, lifted->fit.shape3d, lifted->pose);
    keys.emplace_back(k.name, phi.transpose() * (vectorize(xk) - xbar));
  }
  avatar_lift_ = std::move(*lifted);
  avatar_points_ = avatar.landmarks;
  xbar_ = xbar;
  q_ = q;
  avatar_keys_ = std::move(keys);
  have_avatar_ = true;
  solve();
  return {};
}

Result<void> Transfer::register_user(const track::FaceState& neutral,
                                     const std::vector<UserExpression>& expressions) {
  if (!neutral.ok) {
    return make_error(Errc::kInvalidArgument,
                      "user registration: the neutral frame has no tracked face (" +
                          neutral.reason + "); look at the camera and try again");
  }
  return register_user(neutral_from(neutral), expressions);
}

Result<void> Transfer::register_user(const UserNeutral& neutral,
                                     const std::vector<UserExpression>& expressions) {
  if (!neutral.shape.allFinite() || !(neutral.pose.scale > 0.f)) {
    return make_error(Errc::kInvalidArgument,
                      "user registration: the neutral shape is not finite or has no scale");
  }
  const Basis& phi = generic_basis();
  const ShapeVec ybar = vectorize(neutral.shape);
  std::array<Coeffs, 6> p;
  for (int e = 0; e < 6; ++e) {
    p[e] = phi.transpose() * (vectorize(synthesize(neutral.shape, e)) - ybar);
  }
  std::vector<std::pair<std::string, Coeffs>> keys;
  for (const auto& x : expressions) {
    if (!x.shape.allFinite()) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("user registration: expression '{}' is not finite; record it "
                                    "again", x.name));
    }
    keys.emplace_back(x.name, phi.transpose() * (vectorize(x.shape) - ybar));
  }
  user_ = neutral;
  ybar_ = ybar;
  p_ = p;
  user_keys_ = std::move(keys);
  have_user_ = true;
  solve();
  return {};
}

void Transfer::solve() {
  if (!have_avatar_ || !have_user_) return;
  std::vector<Coeffs> ps, qs;
  for (int e = 0; e < 6; ++e) {
    // A recorded pair with a synthesised expression's name replaces the synthetic one.
    auto real_u = std::find_if(user_keys_.begin(), user_keys_.end(),
                               [&](const auto& k) { return k.first == kExpressions[e]; });
    auto real_a = std::find_if(avatar_keys_.begin(), avatar_keys_.end(),
                               [&](const auto& k) { return k.first == kExpressions[e]; });
    if (real_u != user_keys_.end() && real_a != avatar_keys_.end()) continue;
    ps.push_back(p_[e]);
    qs.push_back(q_[e]);
  }
  for (const auto& [name, pu] : user_keys_) {
    for (const auto& [aname, qa] : avatar_keys_) {
      if (aname == name) {
        ps.push_back(pu);
        qs.push_back(qa);
        break;
      }
    }
  }
  Eigen::Matrix<float, kBasisModes, Eigen::Dynamic> p(kBasisModes, ps.size()),
      q(kBasisModes, qs.size());
  for (size_t i = 0; i < ps.size(); ++i) {
    p.col(i) = ps[i];
    q.col(i) = qs[i];
  }
  pairs_ = static_cast<int>(ps.size());
  r_ = options_.block_mapping ? solve_mapping_by_block(p, q, options_.alpha, options_.max_gain,
                                                       options_.noise_floor)
                              : solve_mapping(p, q, options_.alpha, options_.max_gain,
                                              options_.noise_floor);
  phi_r_ = generic_basis() * r_;
}

track::Shape2D Transfer::apply(const track::FaceState& state) const {
  if (!have_avatar_ || !have_user_ || !state.ok) return avatar_points_;
  const RigidPose up = pose_of(state);
  const track::Shape3D y = pose_normalise(state.points, state.shape3d, up);
  ShapeVec d;
  for (int i = 0; i < track::kNumPoints; ++i) d.segment<3>(3 * i) = y.row(i).transpose();
  d -= ybar_;
  const Coeffs c = generic_basis().transpose() * d;
  ShapeVec x = xbar_ + phi_r_ * c;
  if (options_.residual_weight != 0.f) {
    x.noalias() += options_.residual_weight * (d - generic_basis() * c);
  }

  const RigidPose& ap = avatar_lift_.pose;
  const Eigen::Matrix3f rot = options_.relative_rotation
                                  ? Eigen::Matrix3f(up.rotation * user_.pose.rotation.transpose() *
                                                    ap.rotation)
                                  : up.rotation;
  const float k = up.scale / user_.pose.scale;
  const float s = ap.scale * (1.f + options_.scale_gain * (k - 1.f));
  const Eigen::Vector2f t =
      ap.t + (options_.translation_gain * ap.scale / user_.pose.scale) * (up.t - user_.pose.t);
  const Eigen::Matrix<float, 2, 3> pr = s * rot.topRows<2>();
  track::Shape2D out;
  for (int i = 0; i < track::kNumPoints; ++i) {
    const Eigen::Vector2f q = pr * x.segment<3>(3 * i) + t;
    out(i, 0) = q.x();
    out(i, 1) = q.y();
  }
  return out;
}

NeutralCapture::NeutralCapture(NeutralCaptureOptions options) : options_(options) {
  options_.capacity = std::max(options_.capacity, std::max(options_.min_frames, 1));
  shapes_.resize(options_.capacity);
  poses_.resize(options_.capacity);
}

void NeutralCapture::reset() { count_ = 0; }

bool NeutralCapture::add(const track::FaceState& state) {
  if (!state.ok || state.mouth_openness > options_.max_mouth_openness) return ready();
  if (count_ == 0) first_ns_ = state.timestamp_ns;
  if (count_ < options_.capacity) {
    shapes_[count_] = neutral_from(state).shape;
    poses_[count_] = state.pose;
    ++count_;
  }
  last_ns_ = state.timestamp_ns;
  return ready();
}

bool NeutralCapture::ready() const {
  if (count_ < options_.min_frames) return false;
  return count_ >= options_.capacity ||
         static_cast<double>(last_ns_ - first_ns_) * 1e-9 >= options_.window_s;
}

std::optional<UserNeutral> NeutralCapture::result() const {
  if (!ready()) return std::nullopt;
  // Per-coordinate median of the window: the "typical" face, robust to the expressive
  // frames; the calmest frames are those closest to it.
  track::Shape3D median;
  std::vector<float> col(count_);
  for (int i = 0; i < track::kNumPoints; ++i) {
    for (int c = 0; c < 3; ++c) {
      for (int f = 0; f < count_; ++f) col[f] = shapes_[f](i, c);
      std::nth_element(col.begin(), col.begin() + count_ / 2, col.end());
      median(i, c) = col[count_ / 2];
    }
  }
  std::vector<std::pair<float, int>> score(count_);
  for (int f = 0; f < count_; ++f) score[f] = {(shapes_[f] - median).squaredNorm(), f};
  std::sort(score.begin(), score.end());
  const int keep = std::max(1, static_cast<int>(std::lround(options_.calm_fraction * count_)));
  UserNeutral n;
  track::Pose mean_pose{};
  for (int k = 0; k < keep; ++k) {
    const int f = score[k].second;
    n.shape += shapes_[f];
    mean_pose.yaw_deg += poses_[f].yaw_deg;
    mean_pose.pitch_deg += poses_[f].pitch_deg;
    mean_pose.roll_deg += poses_[f].roll_deg;
    mean_pose.scale += poses_[f].scale;
    mean_pose.tx += poses_[f].tx;
    mean_pose.ty += poses_[f].ty;
  }
  const float inv = 1.f / static_cast<float>(keep);
  n.shape *= inv;
  n.pose.rotation = track::rotation_from_euler(mean_pose.yaw_deg * inv, mean_pose.pitch_deg * inv,
                                               mean_pose.roll_deg * inv);
  n.pose.scale = mean_pose.scale * inv;
  n.pose.t = Eigen::Vector2f(mean_pose.tx * inv, mean_pose.ty * inv);
  return n;
}

Result<void> TransferOptions::validate() const {
  return OptionCheck("transfer options")
      .in_range("alpha", alpha, 0, 1)
      .require(max_gain == 0.f || (max_gain >= 1.f && std::isfinite(max_gain)),
               fmt::format("max_gain = {} must be 0 (no bound) or at least 1", max_gain))
      .in_range("noise_floor", noise_floor, 0, 10)
      .in_range("translation_gain", translation_gain, 0, 1)
      .in_range("scale_gain", scale_gain, 0, 1)
      .in_range("residual_weight", residual_weight, 0, 1)
      .nested(lift.validate())
      .result();
}

Result<void> NeutralCaptureOptions::validate() const {
  return OptionCheck("neutral capture options")
      .above_up_to("window_s", window_s, 0, 600)
      .at_least("min_frames", min_frames, 1)
      .above_up_to("calm_fraction", calm_fraction, 0, 1)
      .above("max_mouth_openness", max_mouth_openness, 0)
      .at_least("capacity", capacity, min_frames)
      .result();
}

}  // namespace guise::transfer
