// The host's log sink: single lines on stderr, info suppressed by --quiet.
#pragma once

#include <rheo/context.hpp>

#include <iostream>
#include <string>

namespace rheo::host {

class StderrLogger : public Logger {
 public:
  explicit StderrLogger(bool quiet, std::string prefix = "") : quiet_(quiet), prefix_(std::move(prefix)) {}
  void info(const std::string& message) override {
    if (!quiet_) std::cerr << prefix_ << message << "\n";
  }
  void warn(const std::string& message) override { std::cerr << prefix_ << "warning: " << message << "\n"; }

 private:
  bool quiet_;
  std::string prefix_;
};

}  // namespace rheo::host
