// SAC learns Pendulum-v1 (the real `pendulum` task plugin code, through rheo::Task).
#include "pendulum_loop.hpp"

#include <gtest/gtest.h>

#include <iostream>

using namespace rheo::agents;

TEST(SacPendulum, LearnsToSwingUpInFourThousandSteps) {
  // CI version of the issue-7 acceptance (20k steps, >= -200 for 3 of 3 seeds; docs/RESULTS.md):
  // 4000 steps with the SB3 zoo settings. A random or zero-torque policy scores about -1200 to
  // -1500 here; our acceptance runs reach -110 to -150 by 3000-4000 steps, so -400 separates
  // "learned the swing-up" from "did not" with margin for seed-to-seed spread.
  rheo::Context ctx;
  Sac sac(loop::pendulum_reference_params(), ctx);
  const auto curve = loop::train_pendulum(sac, 1, 4000, 4000, 10);
  ASSERT_FALSE(curve.empty());
  EXPECT_GE(curve.back().eval_mean, -400.0) << "after " << curve.back().steps << " steps";
  EXPECT_EQ(sac.total_steps(), 4000);
  // One update per step once warm-up (100) is over and the buffer holds a batch (256).
  EXPECT_EQ(sac.updates(), 4000 - 256 + 1);
  std::cout << "  eval return after 4000 steps: " << curve.back().eval_mean << " +- " << curve.back().eval_std << "\n";
}
