// Plugin-level behaviour that holds with or without a GPU (label unit).
#include "lbm_cuda.hpp"
#include "registration.hpp"
#include "test_support.hpp"

#include <rheo/registry.hpp>

#include <gtest/gtest.h>

namespace rheo::lbm_cuda::test {
namespace {

TEST(LbmCudaPlugin, RegistersTheSharedSchema) {
  Registry r;
  register_plugins(r);
  const PluginInfo* info = r.find("lbm_cuda");
  ASSERT_NE(info, nullptr);
  EXPECT_EQ(info->kind(), Kind::Fluid);
  // Same keys, types and defaults as lbm_cpu: the schema object of rheo_lbm_common.
  const Schema shared = lbm::lbm_schema();
  ASSERT_EQ(info->schema.params().size(), shared.params().size());
  for (std::size_t k = 0; k < shared.params().size(); ++k) {
    EXPECT_EQ(info->schema.params()[k].name, shared.params()[k].name);
    EXPECT_EQ(info->schema.params()[k].type, shared.params()[k].type);
  }
}

TEST(LbmCudaPlugin, WithoutGpuRefusesWithAClearMessageElseConstructs) {
  QuietLogger log;
  Context ctx;
  ctx.log = &log;
  const Config config = fluid_config({{"cells", std::vector<std::int64_t>{16, 12, 8}}});
  const std::string why = gpu_unavailable_reason();
  if (!why.empty()) {
    std::printf("no GPU here (%s): checking the refusal\n", why.c_str());
    try {
      LbmCuda solver(config, ctx);
      FAIL() << "constructed without a GPU";
    } catch (const ConfigError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("test.toml:1:1"), std::string::npos) << m;  // names the [fluid] section
      EXPECT_NE(m.find("needs a CUDA GPU"), std::string::npos) << m;
      EXPECT_NE(m.find("plugin = \"lbm_cpu\""), std::string::npos) << m;
    }
  } else {
    std::printf("GPU present: checking construction\n");
    LbmCuda solver(config, ctx);
    EXPECT_EQ(solver.grid().nx, 16);
    EXPECT_EQ(solver.grid().nz, 8);
    EXPECT_NE(log.last.find("lbm_cuda"), std::string::npos);
  }
}

}  // namespace
}  // namespace rheo::lbm_cuda::test
