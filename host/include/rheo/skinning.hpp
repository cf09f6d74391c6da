// Linear-blend skinning of surface markers and the implicit coupling's per-link reduction, written
// once for the host and the device (no Eigen, no std:: containers, no exceptions): bodies that
// move their markers by skinning use these on the host, couplers that keep the markers on a GPU use
// the same functions in their kernels (rheo::Body::skinning_rig, link_frames,
// solve_coupled_step_reduced).
#pragma once

#if defined(__CUDACC__)
#define RHEO_SKIN_HD __host__ __device__
#else
#define RHEO_SKIN_HD
#endif

namespace rheo::skinning {

// One link's pose and twist, world frame, SI: rotation link -> world (row-major, 9), the link
// frame's origin (3), angular velocity (3), velocity of the origin (3).
inline constexpr int kFrameDoubles = 18;
inline constexpr int kRotation = 0, kOrigin = 9, kOmega = 12, kOriginVelocity = 15;

// Adds weight x (position, velocity) of the point at offset c from the link origin (link frame,
// i.e. rest position minus the link origin in the shape frame) to x and u (either may be null):
//   x += w (o + R c),  u += w (v_o + omega x (R c)).
RHEO_SKIN_HD inline void add_point(const double* frame, const double c[3], double weight, double* x, double* u) {
  const double* R = frame + kRotation;
  const double arm[3] = {R[0] * c[0] + R[1] * c[1] + R[2] * c[2], R[3] * c[0] + R[4] * c[1] + R[5] * c[2],
                         R[6] * c[0] + R[7] * c[1] + R[8] * c[2]};
  if (x) {
    const double* o = frame + kOrigin;
    for (int d = 0; d < 3; ++d) x[d] += weight * (o[d] + arm[d]);
  }
  if (u) {
    const double* w = frame + kOmega;
    const double* vo = frame + kOriginVelocity;
    const double wxa[3] = {w[1] * arm[2] - w[2] * arm[1], w[2] * arm[0] - w[0] * arm[2], w[0] * arm[1] - w[1] * arm[0]};
    for (int d = 0; d < 3; ++d) u[d] += weight * (vo[d] + wxa[d]);
  }
}

// The implicit coupling reduced per link (rheo::Body::solve_coupled_step_reduced): fluid point
// masses attached to a link for one step are a rigid spatial inertia plus a momentum, 16 numbers:
//   [0]      sum m                       (kg)
//   [1..4)   sum m c                     (link frame, about the link origin)
//   [4..10)  sum m c c^T: xx xy xz yy yz zz
//   [10..13) sum m (R c) x u             (world frame, about the link origin)
//   [13..16) sum m u                     (world frame)
// with c the mass's offset from the link origin in the link frame and u its velocity.
inline constexpr int kAttachedDoubles = 16;

// Adds one point mass m at offset c with velocity u (world) on the link with pose `frame`.
RHEO_SKIN_HD inline void add_attached(const double* frame, const double c[3], double m, const double u[3], double* out) {
  const double* R = frame + kRotation;
  const double a[3] = {R[0] * c[0] + R[1] * c[1] + R[2] * c[2], R[3] * c[0] + R[4] * c[1] + R[5] * c[2],
                       R[6] * c[0] + R[7] * c[1] + R[8] * c[2]};
  const double mc[3] = {m * c[0], m * c[1], m * c[2]};
  out[0] += m;
  out[1] += mc[0];
  out[2] += mc[1];
  out[3] += mc[2];
  out[4] += mc[0] * c[0];
  out[5] += mc[0] * c[1];
  out[6] += mc[0] * c[2];
  out[7] += mc[1] * c[1];
  out[8] += mc[1] * c[2];
  out[9] += mc[2] * c[2];
  out[10] += m * (a[1] * u[2] - a[2] * u[1]);
  out[11] += m * (a[2] * u[0] - a[0] * u[2]);
  out[12] += m * (a[0] * u[1] - a[1] * u[0]);
  out[13] += m * u[0];
  out[14] += m * u[1];
  out[15] += m * u[2];
}

}  // namespace rheo::skinning
