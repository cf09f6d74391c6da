// Swimming: the gait-driven fish swims forward in still water, faster at a higher tail-beat
// frequency; a passive fish drifts with a flow. The paper's grid spacing and step (dx = 2 cm,
// dt = 4 ms, nu = 1e-4 m^2/s as in FishGym), in a domain cut down for CI (100 x 32 x 16 cells).
#include "swim_support.hpp"

#include <gtest/gtest.h>

using namespace rheo;
using namespace rheo::ibm;
using namespace rheo::ibm::test;

// The gait-driven fish in still water on the paper's grid spacing stays stable: bounded speed and
// yaw, joints following the gait (tail peak-to-peak within a factor 2 of the gait's 0.2 L).
// (Forward swimming itself is the `long` test SwimmingForwardCoarse: it does not pass yet; see
// the README.)
TEST(SwimmingValidation, GaitDrivenFishStaysStable) {
  const SwimResult r = swim(2.0, {100, 32, 16}, 2000, 1.2, false);
  std::printf("gait-driven fish, 2 Hz, 1.2 s: %.3f BL/s, tail peak-to-peak %.3f m\n", r.speed_bl, r.tail_pp);
  ASSERT_TRUE(r.finite);
  EXPECT_LT(std::abs(r.speed_bl), 1.0);
  EXPECT_GT(r.tail_pp, 0.5 * 0.2 * 0.32);
  EXPECT_LT(r.tail_pp, 2.0 * 0.2 * 0.32);
}

// A passive fish (no torques) released in a 0.2 m/s flow is carried downstream: its speed rises
// toward the flow speed and never passes it.
TEST(SwimmingValidation, PassiveFishDriftsWithTheFlow) {
  Scene s;
  s.fluid = make_fluid({{"cells", std::vector<std::int64_t>{100, 32, 16}}, {"dx", 0.02}, {"dt", 0.004}, {"viscosity", 1e-4}, {"max_speed", 0.6}});
  auto fish = std::make_unique<fish::FishBody>(
      rheo::test::make_config(fish::fish_body_schema(), "body",
                              {{"markers", std::int64_t(2000)}, {"position", std::vector<double>{-0.6, 0.0, 0.0}}, {"joint_damping", 0.01}}),
      Context{});
  Body* body = fish.get();
  s.bodies.push_back(std::move(fish));
  s.coupler = make_coupler();
  attach(s);
  s.fluid->set_flow(Flow{0, 0.2});
  s.fluid->reset(1);
  std::vector<double> vx;
  for (int i = 0; i < 300; ++i) {
    s.step();
    vx.push_back(body->state().root.velocity.x());
    ASSERT_TRUE(std::isfinite(vx.back()));
  }
  std::printf("passive fish in 0.2 m/s: u = %.3f, %.3f m/s after 0.4, 1.2 s\n", vx[99], vx[299]);
  EXPECT_GT(vx[299], 0.5 * 0.2);  // measured 0.178 after 1 s
  EXPECT_GT(vx[299], vx[99]);
  EXPECT_LT(*std::max_element(vx.begin(), vx.end()), 1.05 * 0.2);
  EXPECT_LT(std::abs(body->state().root.velocity.y()), 0.1 * 0.2);
}
