// Test helper: a validated-looking Config from a schema's defaults plus overrides, as the host
// would hand it to a plugin (every declared key present, declared types).
#pragma once

#include <rheo/config.hpp>
#include <rheo/params.hpp>

#include <map>
#include <stdexcept>
#include <string>

namespace rheo::test {

inline Config make_config(const Schema& schema, const std::string& section, const std::map<std::string, Value>& overrides = {}) {
  Config c(section, SourceLocation{"test.toml", 1, 1});
  for (const auto& p : schema.params())
    if (p.default_value) c.set(p.name, *p.default_value, SourceLocation{"test.toml", 1, 1});
  std::uint32_t line = 2;
  for (const auto& [k, v] : overrides) {
    if (!schema.find(k)) throw std::invalid_argument("test config: undeclared key " + k);
    c.set(k, v, SourceLocation{"test.toml", line++, 1});
  }
  return c;
}

}  // namespace rheo::test
