// Unit tests of the shared lattice math: velocity-set moments, equilibrium moments, collision
// invariants (mass, momentum gain F per step), boundary source rules.
#include <rheo_lbm/lattice.hpp>

#include <gtest/gtest.h>

#include <cmath>

using namespace rheo::lbm;

template <class VS>
void check_isotropy() {
  // Lattice tensors up to 4th order must be those of a Maxwellian with c_s^2 = 1/3:
  // sum w = 1, sum w c_a c_b = delta/3, sum w c_a^2 c_b^2 = 1/9 (a != b), sum w c_a^4 = 1/3.
  double w0 = 0, c2[3][3] = {}, c4xx = 0, c2x2y = 0;
  auto c = [](int i, int a) { return double(VS::c(i, a)); };
  for (int i = 0; i < VS::Q; ++i) {
    w0 += VS::w(i);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) c2[a][b] += VS::w(i) * c(i, a) * c(i, b);
    c4xx += VS::w(i) * std::pow(VS::c(i, 0), 4);
    c2x2y += VS::w(i) * c(i, 0) * c(i, 0) * c(i, 1) * c(i, 1);
    EXPECT_EQ(VS::c(opposite(i), 0), -VS::c(i, 0));
    EXPECT_EQ(VS::c(opposite(i), 1), -VS::c(i, 1));
    EXPECT_EQ(VS::c(opposite(i), 2), -VS::c(i, 2));
  }
  // float weights summed in double: 1e-6 covers float rounding of 1/3, 1/18, 1/36 ...
  EXPECT_NEAR(w0, 1.0, 1e-6);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) EXPECT_NEAR(c2[a][b], a == b ? 1.0 / 3.0 : 0.0, 1e-6);
  EXPECT_NEAR(c4xx, 1.0 / 3.0, 1e-6);
  EXPECT_NEAR(c2x2y, 1.0 / 9.0, 1e-6);
}

TEST(Lattice, VelocitySetsAreIsotropic) {
  check_isotropy<D3Q19>();
  check_isotropy<D3Q27>();
}

template <class VS>
void check_equilibrium_moments() {
  float feq[VS::Q];
  const float drho = 0.01f, u[3] = {0.05f, -0.03f, 0.02f};
  equilibrium<VS>(drho, u[0], u[1], u[2], feq);
  float r, j[3];
  moments<VS>(feq, r, j[0], j[1], j[2]);
  // float32 rounding of ~20 terms of size <= 0.3: 1e-6 absolute.
  EXPECT_NEAR(r, drho, 1e-6);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(j[a], (1 + drho) * u[a], 1e-6);
}

TEST(Lattice, EquilibriumHasTheRequestedMoments) {
  check_equilibrium_moments<D3Q19>();
  check_equilibrium_moments<D3Q27>();
}

template <class VS, CollisionModel M, LesModel L>
void check_collision_invariants() {
  // A perturbed state: equilibrium plus a non-equilibrium bump.
  float f[VS::Q];
  equilibrium<VS>(0.02f, 0.04f, 0.01f, -0.02f, f);
  for (int i = 0; i < VS::Q; ++i) f[i] += 1e-3f * float((i * 7) % 5 - 2) * VS::w(i);
  float r0, j0[3];
  moments<VS>(f, r0, j0[0], j0[1], j0[2]);
  const float F[3] = {1e-4f, -2e-4f, 3e-5f};
  CollisionParams p = make_collision_params(0.52f, 3.0f / 16.0f, L == LesModel::Smagorinsky ? 0.1f : 0.0f);
  const CellState<float> s = collide<VS, M, L, true>(f, F[0], F[1], F[2], p);
  float r1, j1[3];
  moments<VS>(f, r1, j1[0], j1[1], j1[2]);
  // Mass is conserved; momentum grows by exactly F per step (Guo forcing); float32: 2e-7.
  EXPECT_NEAR(r1, r0, 2e-7);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(j1[a], j0[a] + F[a], 2e-7) << "axis " << a;
  // Reported velocity is (j + F/2) / rho of the pre-collision state.
  EXPECT_NEAR(s.ux, (j0[0] + 0.5f * F[0]) / (1 + r0), 1e-7);
  EXPECT_NEAR(s.drho, r0, 1e-7);
}

TEST(Lattice, CollisionConservesMassAndAddsTheForce) {
  check_collision_invariants<D3Q19, CollisionModel::BGK, LesModel::None>();
  check_collision_invariants<D3Q19, CollisionModel::TRT, LesModel::None>();
  check_collision_invariants<D3Q19, CollisionModel::Regularized, LesModel::None>();
  check_collision_invariants<D3Q19, CollisionModel::Regularized, LesModel::Smagorinsky>();
  check_collision_invariants<D3Q27, CollisionModel::BGK, LesModel::Smagorinsky>();
  check_collision_invariants<D3Q27, CollisionModel::Regularized, LesModel::Smagorinsky>();
}

TEST(Lattice, EquilibriumIsAFixedPointWithoutForce) {
  float f[19], feq[19];
  equilibrium<D3Q19>(0.01f, 0.1f, 0.05f, 0.0f, feq);
  for (int i = 0; i < 19; ++i) f[i] = feq[i];
  CollisionParams p = make_collision_params(0.50003f, 0.1875f, 0.1f);
  collide<D3Q19, CollisionModel::Regularized, LesModel::Smagorinsky, false>(f, 0.f, 0.f, 0.f, p);
  for (int i = 0; i < 19; ++i) EXPECT_NEAR(f[i], feq[i], 1e-7) << i;
}

TEST(Lattice, SmagorinskyRaisesTauWithStrain) {
  CollisionParams p = make_collision_params(0.50003f, 0.1875f, 0.1f);
  float zero[6] = {0, 0, 0, 0, 0, 0};
  EXPECT_FLOAT_EQ(smagorinsky_tau(p, zero, 1.0f), 0.50003f);
  // Shear: Pi_xy = 1e-3 -> |Pi| = sqrt(2) 1e-3; tau = (t0 + sqrt(t0^2 + 18 sqrt2 C^2 |Pi|)) / 2.
  float shear[6] = {0, 0, 0, 1e-3f, 0, 0};
  const double t0 = 0.50003, k = 18 * std::sqrt(2.0) * 0.01 * std::sqrt(2.0) * 1e-3;
  EXPECT_NEAR(smagorinsky_tau(p, shear, 1.0f), 0.5 * (t0 + std::sqrt(t0 * t0 + k)), 1e-6);
}

TEST(Lattice, StreamSourceRules) {
  BoxBoundary b{{8, 8, 4}, {FaceKind::Inlet, FaceKind::Outflow, FaceKind::Periodic, FaceKind::Periodic,
                           FaceKind::Wall, FaceKind::Outflow}};
  int sx, sy, sz;
  EXPECT_EQ(stream_source(b, 3, 3, 2, 1, 0, 0, sx, sy, sz), Source::Cell);
  EXPECT_EQ(sx, 2);
  EXPECT_EQ(stream_source(b, 0, 3, 2, 1, 0, 0, sx, sy, sz), Source::Inlet);
  EXPECT_EQ(stream_source(b, 7, 3, 2, -1, 0, 0, sx, sy, sz), Source::Outflow);
  EXPECT_EQ(stream_source(b, 3, 0, 2, 0, 1, 0, sx, sy, sz), Source::Cell);  // periodic wrap
  EXPECT_EQ(sy, 7);
  EXPECT_EQ(stream_source(b, 0, 3, 0, 1, 0, 1, sx, sy, sz), Source::Wall);  // wall beats inlet
  EXPECT_EQ(stream_source(b, 0, 3, 3, 1, 0, -1, sx, sy, sz), Source::Inlet); // inlet beats outflow
}

TEST(Lattice, SpongeOnlyNearOpenFaces) {
  BoxBoundary b{{32, 32, 16}, {FaceKind::Inlet, FaceKind::Outflow, FaceKind::Periodic, FaceKind::Periodic,
                               FaceKind::Wall, FaceKind::Wall}};
  CollisionParams p = make_collision_params(0.5f, 0.1875f, 0.1f);
  p.sponge_cells = 8;
  p.sponge_tau = 0.05f;
  EXPECT_FLOAT_EQ(sponge_tau_increment(b, p, 0, 16, 8), 0.05f);   // on the inlet face
  EXPECT_FLOAT_EQ(sponge_tau_increment(b, p, 31, 16, 8), 0.05f);  // on the outflow face
  // d = 4 of 8: (1 - 4/8)^2 = 1/4 of the full increase.
  EXPECT_FLOAT_EQ(sponge_tau_increment(b, p, 4, 16, 8), 0.0125f);
  EXPECT_FLOAT_EQ(sponge_tau_increment(b, p, 8, 16, 8), 0.0f);    // 8 cells in: none
  EXPECT_FLOAT_EQ(sponge_tau_increment(b, p, 16, 0, 0), 0.0f);    // periodic and wall faces: none
  p.sponge_cells = 0;
  EXPECT_FLOAT_EQ(sponge_tau_increment(b, p, 0, 16, 8), 0.0f);
}

TEST(Lattice, OutflowGhostIsAmbientEquilibriumWithoutBackflow) {
  BoxBoundary b{{8, 8, 8}, {FaceKind::Inlet, FaceKind::Outflow, FaceKind::Outflow, FaceKind::Outflow,
                            FaceKind::Outflow, FaceKind::Outflow}};
  // Own state: rho 1.01, moving +x (out through x_max) and -y (out through y_min).
  float own[19];
  equilibrium<D3Q19>(0.01f, 0.05f, -0.02f, 0.0f, own);
  // Cell on x_max, population -x (from beyond x_max): ghost at rho 1, own velocity (outward: kept).
  float feq[19];
  equilibrium<D3Q19>(0.0f, 0.05f, -0.02f, 0.0f, feq);
  EXPECT_NEAR(outflow_ghost<D3Q19>(b, 7, 4, 4, 2, own), feq[2], 1e-7);
  // A cell on y_max moving -y (into the box through y_max) gets u_y clipped to 0 there.
  equilibrium<D3Q19>(0.0f, 0.05f, 0.0f, 0.0f, feq);
  EXPECT_NEAR(outflow_ghost<D3Q19>(b, 4, 7, 4, 4, own), feq[4], 1e-7);  // i = 4: c = (0, -1, 0)
}
