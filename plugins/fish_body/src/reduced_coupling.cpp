// FishBody's side of couplers that keep the markers on a device (rheo::Body::skinning_rig,
// link_frames, solve_coupled_step_reduced): the rig is uploaded once, per step only the link frames
// go to the device and the per-link sums of the attached fluid come back (16 numbers per link),
// instead of 10000 markers each way.
#include "rheo_fish/bodies.hpp"

#include <rheo/errors.hpp>

#include <cmath>
#include <string>

namespace rheo::fish {

void FishBody::pack_frames(const VecX& q, const VecX& v, std::span<double> frames) const {
  std::vector<Mat3> R;
  std::vector<Vec3> origin, omega, v_origin;
  link_kinematics(q, v, R, origin, omega, v_origin);
  for (std::size_t k = 0; k < links_; ++k) {
    double* f = frames.data() + k * skinning::kFrameDoubles;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) f[skinning::kRotation + 3 * r + c] = R[k](r, c);
    for (int d = 0; d < 3; ++d) {
      f[skinning::kOrigin + d] = origin[k][d];
      f[skinning::kOmega + d] = omega[k][d];
      f[skinning::kOriginVelocity + d] = v_origin[k][d];
    }
  }
}

void FishBody::refresh_markers() const {
  skin(q_, v_, markers_.x.data(), markers_.y.data(), markers_.z.data(), markers_.vx.data(), markers_.vy.data(), markers_.vz.data());
  markers_stale_ = false;
}

Body::SkinningRig FishBody::skinning_rig() const {
  const std::size_t n = markers_.rest.size();
  if (rig_link_.size() != 2 * n) {
    rig_offset_.assign(6 * n, 0.0);
    rig_weight_.assign(2 * n, 0.0);
    rig_link_.assign(2 * n, -1);
    for (std::size_t i = 0; i < n; ++i)
      for (int s = 0; s < 2; ++s) {
        const std::int32_t k = markers_.links[i][s];
        rig_link_[2 * i + std::size_t(s)] = k;
        if (k < 0) continue;
        rig_weight_[2 * i + std::size_t(s)] = markers_.weights[i][s];
        const Vec3 c = markers_.rest[i] - link_origin_[std::size_t(k)];  // the same offset skin() uses
        for (int d = 0; d < 3; ++d) rig_offset_[6 * i + 3 * std::size_t(s) + std::size_t(d)] = c[d];
      }
  }
  return SkinningRig{n, rig_offset_.data(), rig_link_.data(), rig_weight_.data()};
}

void FishBody::link_frames(std::span<double> frames) const {
  if (frames.size() != links_ * std::size_t(skinning::kFrameDoubles))
    throw Error("fish_body: link_frames needs " + std::to_string(links_ * std::size_t(skinning::kFrameDoubles)) + " values, got " +
                std::to_string(frames.size()));
  pack_frames(q_, v_, frames);
}

void FishBody::solve_coupled_step_reduced(double dt, std::span<const double> attached, std::span<double> end_frames) {
  if (!(dt > 0)) throw Error("fish_body: solve_coupled_step_reduced needs dt > 0");
  const std::size_t per = std::size_t(skinning::kAttachedDoubles), frame = std::size_t(skinning::kFrameDoubles);
  if (attached.size() != links_ * per || end_frames.size() != links_ * frame)
    throw Error("fish_body: solve_coupled_step_reduced got " + std::to_string(attached.size()) + " sums and " +
                std::to_string(end_frames.size()) + " frame values for " + std::to_string(links_) + " links");
  std::vector<double> m_sum(links_);
  std::vector<Vec3> m_c(links_);
  std::vector<Mat3> m_cc(links_);
  std::vector<Vec6> momentum(links_);
  for (std::size_t k = 0; k < links_; ++k) {
    const double* a = attached.data() + k * per;
    for (std::size_t j = 0; j < per; ++j)
      if (!std::isfinite(a[j])) throw Error("fish_body: solve_coupled_step_reduced got non-finite sums");
    if (a[0] < 0) throw Error("fish_body: solve_coupled_step_reduced got a negative attached mass");
    m_sum[k] = a[0];
    m_c[k] = Vec3(a[1], a[2], a[3]);
    m_cc[k] << a[4], a[5], a[6], a[5], a[7], a[8], a[6], a[8], a[9];
    momentum[k] << a[10], a[11], a[12], a[13], a[14], a[15];
  }
  solve_attached(dt, m_sum, m_c, m_cc, momentum);
  pack_frames(coupled_q_, coupled_v_, end_frames);
}

}  // namespace rheo::fish
