// What the host hands every plugin at construction, besides its configuration.
#pragma once

#include <rheo/api.hpp>

#include <filesystem>
#include <string>

namespace rheo {

// Log sink owned by the host. Messages are single lines; the host prefixes them with the plugin name.
class RHEO_EXPORT Logger {
 public:
  virtual ~Logger() = default;
  virtual void info(const std::string& message) = 0;
  virtual void warn(const std::string& message) = 0;
};

struct Context {
  std::filesystem::path run_dir;  // this run's output folder; empty when the plugin must write nothing (tests, bench)
  int threads = 1;                // OpenMP threads this run may use
  Logger* log = nullptr;          // never null when built by the host
  bool quiet = false;             // no progress output on stderr
};

}  // namespace rheo
