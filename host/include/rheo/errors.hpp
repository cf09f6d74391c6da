// The only exception types that cross the host/plugin boundary.
#pragma once

#include <rheo/api.hpp>

#include <cstdint>
#include <stdexcept>
#include <string>

namespace rheo {

// Where a value came from in a scene file; line/column are 1-based, 0 when unknown.
struct SourceLocation {
  std::string file;
  std::uint32_t line = 0;
  std::uint32_t column = 0;

  // "FILE:LINE:COL" (or just "FILE" / "<scene>" when line is unknown).
  std::string str() const {
    std::string s = file.empty() ? std::string("<scene>") : file;
    // Appended piece by piece: `":" + std::to_string(...)` trips GCC 12's false -Wrestrict.
    if (line > 0) {
      s += ':';
      s += std::to_string(line);
      s += ':';
      s += std::to_string(column);
    }
    return s;
  }
};

// Any failure a plugin or the host reports to the user. The message is complete on its own.
class RHEO_EXPORT Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A scene/configuration problem tied to a key. what() is "FILE:LINE:COL: error: MESSAGE".
class RHEO_EXPORT ConfigError : public Error {
 public:
  ConfigError(SourceLocation where, std::string key, std::string message)
      : Error(where.str() + ": error: " + message),
        where_(std::move(where)),
        key_(std::move(key)),
        message_(std::move(message)) {}
  const SourceLocation& where() const { return where_; }
  const std::string& key() const { return key_; }
  const std::string& message() const { return message_; }

 private:
  SourceLocation where_;
  std::string key_;
  std::string message_;
};

// The simulation left its stable range (NaN, runaway velocity). Episode-level: the runner
// flags the episode `diverged`, logs the message and goes on.
class RHEO_EXPORT DivergenceError : public Error {
 public:
  using Error::Error;
};

}  // namespace rheo
