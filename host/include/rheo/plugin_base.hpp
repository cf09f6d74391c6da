// Common base of every object a plugin factory returns.
#pragma once

#include <rheo/api.hpp>

namespace rheo {

// Kinds of plugin, one role interface each.
enum class Kind { Fluid, Coupler, Body, Task, Agent };

inline const char* to_string(Kind k) {
  switch (k) {
    case Kind::Fluid: return "fluid";
    case Kind::Coupler: return "coupler";
    case Kind::Body: return "body";
    case Kind::Task: return "task";
    case Kind::Agent: return "agent";
  }
  return "?";
}

class RHEO_EXPORT Plugin {
 public:
  virtual ~Plugin() = default;
  Plugin() = default;
  Plugin(const Plugin&) = delete;
  Plugin& operator=(const Plugin&) = delete;
};

}  // namespace rheo
