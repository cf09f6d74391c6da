// Articulated-body dynamics of the fish without fluid: ABA against CRBA, conservation laws.
#include "rheo_fish/bodies.hpp"
#include "test_config.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <cmath>
#include <random>

using namespace rheo;
using namespace rheo::fish;

namespace {

FishBody make_fish(std::map<std::string, Value> overrides) {
  overrides.emplace("markers", std::int64_t(200));
  return FishBody(test::make_config(fish_body_schema(), "body", overrides), Context{});
}

// A random but valid state: joint angles inside the limits, arbitrary velocities.
void randomize(FishBody& fish, std::mt19937_64& rng, double speed) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  VecX q = fish.q(), v = fish.v();
  const auto& m = fish.model();
  for (int i = 0; i < m.num_bodies(); ++i) {
    const int iq = m.q_index(i);
    if (m.body(i).joint == JointType::Free) {
      for (int k = 0; k < 3; ++k) q[iq + k] = u(rng);
      Eigen::Quaterniond r(u(rng), u(rng), u(rng), u(rng));
      r.normalize();
      q.segment<4>(iq + 3) << r.w(), r.x(), r.y(), r.z();
    } else {
      q[iq] = 0.1 * u(rng);
    }
  }
  for (int k = 0; k < v.size(); ++k) v[k] = speed * u(rng);
  fish.set_generalized_state(q, v);
}

}  // namespace

// ABA (O(n) recursion) and M^-1 (tau - C) from CRBA + RNEA are independent computations of the
// same forward dynamics; they differ only by rounding (accelerations ~1e2..1e4, double precision).
TEST(FishDynamics, AbaMatchesCompositeRigidBodySolve) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const char* root : {"free", "planar"}) {
    FishBody fish = make_fish({{"root", std::string(root)}});
    const Model& m = fish.model();
    for (int trial = 0; trial < 20; ++trial) {
      randomize(fish, rng, 2.0);
      VecX tau(m.nv());
      for (int k = 0; k < tau.size(); ++k) tau[k] = 0.05 * u(rng);
      std::vector<Vec6> f(m.num_bodies());
      for (auto& fi : f)
        for (int k = 0; k < 6; ++k) fi[k] = 0.1 * u(rng);
      const VecX a1 = m.forward_dynamics(fish.q(), fish.v(), tau, f);
      const VecX a2 = m.forward_dynamics_crba(fish.q(), fish.v(), tau, f);
      const double scale = std::max(1.0, a2.cwiseAbs().maxCoeff());
      EXPECT_LT((a1 - a2).cwiseAbs().maxCoeff() / scale, 1e-10) << root << " trial " << trial;
      // And the mass matrix is symmetric positive definite.
      const MatX M = m.mass_matrix(fish.q());
      EXPECT_LT((M - M.transpose()).cwiseAbs().maxCoeff(), 1e-14);
      EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatX>(M).eigenvalues().minCoeff(), 0.0);
    }
  }
}

// Internal joint torques (and the joint-limit impulses, also internal) cannot change the total
// momentum of a free fish; what changes it is RK4's truncation error (0.5 ms substeps here).
TEST(FishDynamics, FreeFishConservesMomentumUnderRandomTorques) {
  FishBody fish = make_fish({{"root", std::string("free")}, {"substeps", std::int64_t(8)}});
  VecX v = fish.v();
  v.head<6>() << 0.3, -0.2, 0.5, 0.1, 0.05, -0.02;  // a tumbling, drifting head
  fish.set_generalized_state(fish.q(), v);
  const Vec6 h0 = fish.model().momentum(fish.q(), fish.v());
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> tau(fish.num_joints());
  double worst_angular = 0, worst_linear = 0, max_joint = 0;
  for (int step = 0; step < 1000; ++step) {
    if (step % 10 == 0) {
      for (auto& t : tau) t = 0.002 * u(rng);
      fish.set_joint_torques(tau);
    }
    fish.step(0.004);
    const Vec6 h = fish.model().momentum(fish.q(), fish.v());
    worst_angular = std::max(worst_angular, (h.head<3>() - h0.head<3>()).norm() / h0.head<3>().norm());
    worst_linear = std::max(worst_linear, (h.tail<3>() - h0.tail<3>()).norm() / h0.tail<3>().norm());
    for (double qj : fish.state().joint_positions) max_joint = std::max(max_joint, std::abs(qj));
  }
  EXPECT_LT(worst_linear, 1e-9);
  EXPECT_LT(worst_angular, 1e-9);
  EXPECT_GT(max_joint, 0.05) << "torques too small to exercise the joints";
  std::printf("momentum drift over 1000 steps: linear %.3g, angular %.3g (max |joint| %.3f rad)\n", worst_linear,
              worst_angular, max_joint);
}

// No torques, an initial joint velocity: kinetic (+ spring) energy is conserved by the exact
// dynamics; the integrator's drift must stay below 1e-6 relative per 1000 steps.
TEST(FishDynamics, EnergyDriftWithoutTorques) {
  struct Case { const char* root; double stiffness; };
  for (const Case c : {Case{"free", 0.0}, Case{"free", 0.01}, Case{"planar", 0.01}}) {
    FishBody fish = make_fish({{"root", std::string(c.root)}, {"joint_stiffness", c.stiffness},
                               {"joint_limits", std::vector<double>{3.0}},
                               {"initial_joint_velocities", std::vector<double>{0.3, -0.3, 0.3, -0.3}}});
    const double e0 = fish.energy();
    ASSERT_GT(e0, 0.0);
    double worst = 0;
    for (int step = 0; step < 1000; ++step) {
      fish.step(0.004);
      worst = std::max(worst, std::abs(fish.energy() - e0) / e0);
    }
    EXPECT_LT(worst, 1e-6) << c.root << " stiffness " << c.stiffness;
    std::printf("energy drift over 1000 steps (%s, k = %.3g): %.3g\n", c.root, c.stiffness, worst);
  }
}

// Joint limits hold against a steady torque. Speculative stops aim each joint at its limit at the
// end of the substep from the predicted acceleration; what is left is the prediction's error,
// O(h^3 da/dt). At 0.05 N m (link inertias ~1e-5 kg m^2: ~5e3 rad/s^2) that is below 0.005 rad.
// At the full 2 N m in vacuum (~1e5 rad/s^2, the whole fish spinning up) it stays stable; we allow
// 0.05 rad (measured 0.016 on 4 substeps; 10% of the 0.52 rad limit).
TEST(FishDynamics, JointLimitsHold) {
  struct Case { double effort, allowed; };
  for (const Case c : {Case{0.05, 0.005}, Case{2.0, 0.05}}) {
    FishBody fish = make_fish({{"effort_limit", c.effort}});
    fish.set_joint_torques(std::vector<double>(4, c.effort));
    const std::vector<double> lim = {0.13, 0.52, 0.52, 0.52};
    double worst_over = 0;
    for (int step = 0; step < 500; ++step) {
      fish.step(0.004);
      const auto st = fish.state();
      for (std::size_t j = 0; j < lim.size(); ++j) worst_over = std::max(worst_over, std::abs(st.joint_positions[j]) - lim[j]);
    }
    std::printf("effort %.3g N m: largest joint-limit overshoot %.4f rad\n", c.effort, worst_over);
    EXPECT_LT(worst_over, c.allowed) << "effort " << c.effort;
    EXPECT_TRUE(fish.q().allFinite());
    EXPECT_TRUE(fish.v().allFinite());
  }
}

TEST(FishDynamics, TorquesAreClampedToTheEffortLimit) {
  FishBody fish = make_fish({{"effort_limit", 0.5}});
  fish.set_joint_torques(std::vector<double>{10, -10, 0.2, 0});
  // One tiny step from rest: the joint accelerations follow the clamped torques.
  FishBody ref = make_fish({{"effort_limit", 0.5}});
  ref.set_joint_torques(std::vector<double>{0.5, -0.5, 0.2, 0});
  fish.step(1e-4);
  ref.step(1e-4);
  EXPECT_LT((fish.v() - ref.v()).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_THROW(fish.set_joint_torques(std::vector<double>{1, 2}), Error);
}
