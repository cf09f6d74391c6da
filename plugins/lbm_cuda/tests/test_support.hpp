// Helpers shared by the lbm_cuda tests: a validated-looking Config from the shared schema.
#pragma once

#include "device_info.hpp"

#include <rheo/config.hpp>
#include <rheo/context.hpp>
#include <rheo_lbm/params.hpp>

#include <cstdio>
#include <string>
#include <utility>
#include <vector>

namespace rheo::lbm_cuda::test {

// Every key at its schema default, then the overrides: what the host hands a plugin.
inline Config fluid_config(const std::vector<std::pair<std::string, Value>>& overrides = {}) {
  Config c("fluid", SourceLocation{"test.toml", 1, 1});
  const Schema schema = lbm::lbm_schema();
  for (const ParamSpec& p : schema.params())
    if (p.default_value) c.set(p.name, *p.default_value, SourceLocation{"test.toml", 1, 1});
  std::uint32_t line = 2;
  for (const auto& [key, value] : overrides) c.set(key, value, SourceLocation{"test.toml", line++, 1});
  return c;
}

class QuietLogger : public Logger {
 public:
  void info(const std::string& m) override { last = m; }
  void warn(const std::string& m) override { last = m; }
  std::string last;
};

// Empty when the GPU tests can run; else the reason, printed with GTEST_SKIP.
inline std::string gpu_skip_reason() {
  const std::string why = gpu_unavailable_reason();
  return why.empty() ? why : "skipped: needs a CUDA GPU (" + why + ")";
}

}  // namespace rheo::lbm_cuda::test
