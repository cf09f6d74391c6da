// Swimming: the gait-driven fish swims forward in still water, faster at a higher tail-beat
// frequency; a passive fish drifts with a flow. The paper's grid spacing and step (dx = 2 cm,
// dt = 4 ms, nu = 1e-4 m^2/s as in FishGym), in a domain cut down for CI (100 x 32 x 16 cells).
#include "swim_support.hpp"

#include <gtest/gtest.h>

using namespace rheo;
using namespace rheo::ibm;
using namespace rheo::ibm::test;

// Plausibility bands from REFERENCES.md §5 and the issue: 0.2-2 body lengths per second and
// St 0.2-1.0 (efficient swimmers 0.2-0.4; a coarse, viscous (100x water) model swims less
// efficiently, hence the wider upper bound).
TEST(SwimmingValidation, GaitSwimsForwardFasterAtHigherFrequency) {
  const SwimResult slow = swim(2.0, {100, 32, 16}, 2000, 4.0);
  const SwimResult fast = swim(3.0, {100, 32, 16}, 2000, 4.0);
  std::printf("swimming, coarse CPU: 2 Hz: %.3f BL/s, tail %.3f m, St %.3f; 3 Hz: %.3f BL/s, tail %.3f m, St %.3f\n", slow.speed_bl,
              slow.tail_pp, slow.strouhal, fast.speed_bl, fast.tail_pp, fast.strouhal);
  ASSERT_TRUE(slow.finite && fast.finite);
  for (const SwimResult* r : {&slow, &fast}) {
    EXPECT_GT(r->speed_bl, 0.2);
    EXPECT_LT(r->speed_bl, 2.0);
    EXPECT_GT(r->strouhal, 0.2);
    EXPECT_LT(r->strouhal, 1.0);
  }
  EXPECT_GT(fast.speed_bl, slow.speed_bl);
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
  for (int i = 0; i < 500; ++i) {
    s.step();
    vx.push_back(body->state().root.velocity.x());
    ASSERT_TRUE(std::isfinite(vx.back()));
  }
  std::printf("passive fish in 0.2 m/s: u = %.3f, %.3f, %.3f m/s after 0.4, 1, 2 s\n", vx[99], vx[249], vx[499]);
  EXPECT_GT(vx[499], 0.5 * 0.2);
  EXPECT_GT(vx[499], vx[99]);
  EXPECT_LT(*std::max_element(vx.begin(), vx.end()), 1.05 * 0.2);
  EXPECT_LT(std::abs(body->state().root.velocity.y()), 0.1 * 0.2);
}
