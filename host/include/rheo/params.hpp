// Parameter schema: what a plugin declares about each of its scene keys, before anything is
// constructed. The host validates scenes against it, fills defaults, prints it (`rheo plugins`).
#pragma once

#include <rheo/api.hpp>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace rheo {

enum class ParamType { Bool, Int, Real, String, RealList, IntList, StringList };

inline const char* to_string(ParamType t) {
  switch (t) {
    case ParamType::Bool: return "bool";
    case ParamType::Int: return "int";
    case ParamType::Real: return "real";
    case ParamType::String: return "string";
    case ParamType::RealList: return "real[]";
    case ParamType::IntList: return "int[]";
    case ParamType::StringList: return "string[]";
  }
  return "?";
}

// A scene value. Int is accepted where Real is declared (the host converts).
using Value = std::variant<bool, std::int64_t, double, std::string, std::vector<double>,
                           std::vector<std::int64_t>, std::vector<std::string>>;

struct ParamSpec {
  std::string name;                   // key in the plugin's scene section
  ParamType type = ParamType::Real;
  std::string unit;                   // SI unit ("m", "m/s", "m^2/s", "rad", "1" ...); "" if none
  std::optional<Value> default_value; // empty: the key is required
  std::optional<double> min, max;     // inclusive bounds for numbers (and each list element)
  std::vector<std::string> choices;   // allowed values for String / StringList, when restricted
  std::string doc;                    // one line
  std::size_t length = 0;             // lists: the exact number of elements (0: any number)

  bool required() const { return !default_value.has_value(); }
};

// Fluent construction, so schemas read as tables:
//   Schema s;
//   s.real("viscosity", "m^2/s", 1e-6, "kinematic viscosity").range(1e-8, 1.0);
//   s.integers("cells", "1", {200, 200, 50}, "cells along x, y, z").range(4, 4096).length(3);
class Schema {
 public:
  class Builder {
   public:
    explicit Builder(ParamSpec& p) : p_(p) {}
    Builder& range(double lo, double hi) { p_.min = lo; p_.max = hi; return *this; }
    Builder& min(double lo) { p_.min = lo; return *this; }
    Builder& max(double hi) { p_.max = hi; return *this; }
    Builder& choices(std::vector<std::string> c) { p_.choices = std::move(c); return *this; }
    Builder& required() { p_.default_value.reset(); return *this; }
    Builder& length(std::size_t n) { p_.length = n; return *this; }

   private:
    ParamSpec& p_;
  };

  Builder add(ParamSpec p) {
    params_.push_back(std::move(p));
    return Builder(params_.back());
  }
  Builder boolean(std::string name, bool def, std::string doc) {
    return add({std::move(name), ParamType::Bool, "", Value{def}, {}, {}, {}, std::move(doc)});
  }
  Builder integer(std::string name, std::string unit, std::int64_t def, std::string doc) {
    return add({std::move(name), ParamType::Int, std::move(unit), Value{def}, {}, {}, {},
                std::move(doc)});
  }
  Builder real(std::string name, std::string unit, double def, std::string doc) {
    return add({std::move(name), ParamType::Real, std::move(unit), Value{def}, {}, {}, {},
                std::move(doc)});
  }
  Builder string(std::string name, std::string def, std::string doc) {
    return add({std::move(name), ParamType::String, "", Value{std::move(def)}, {}, {}, {},
                std::move(doc)});
  }
  Builder reals(std::string name, std::string unit, std::vector<double> def, std::string doc) {
    return add({std::move(name), ParamType::RealList, std::move(unit), Value{std::move(def)},
                {}, {}, {}, std::move(doc)});
  }
  Builder integers(std::string name, std::string unit, std::vector<std::int64_t> def,
                   std::string doc) {
    return add({std::move(name), ParamType::IntList, std::move(unit), Value{std::move(def)},
                {}, {}, {}, std::move(doc)});
  }
  Builder strings(std::string name, std::vector<std::string> def, std::string doc) {
    return add({std::move(name), ParamType::StringList, "", Value{std::move(def)}, {}, {}, {},
                std::move(doc)});
  }

  const std::vector<ParamSpec>& params() const { return params_; }
  const ParamSpec* find(const std::string& name) const {
    for (const auto& p : params_)
      if (p.name == name) return &p;
    return nullptr;
  }

 private:
  // std::vector of ParamSpec: Builder holds a reference only until the next add().
  std::vector<ParamSpec> params_;
};

}  // namespace rheo
