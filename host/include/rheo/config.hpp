// The host-owned, already validated view of one plugin's scene section. Plugins never see toml++.
// Every declared key is present (defaults filled in); values have their declared types.
#pragma once

#include <rheo/errors.hpp>
#include <rheo/params.hpp>

#include <cstdint>
#include <map>
#include <string>
#include <type_traits>
#include <vector>

namespace rheo {

class Config {
 public:
  struct Entry {
    Value value;
    SourceLocation where;  // where the value was written; the section header for defaults
  };

  Config() = default;
  Config(std::string section, SourceLocation where) : section_(std::move(section)), where_(std::move(where)) {}

  // Typed access. T is one of bool, std::int64_t, int, double, std::string, std::vector<double>,
  // std::vector<std::int64_t>, std::vector<std::string>. A missing key or wrong type throws
  // ConfigError (a plugin bug: the host validated the section against the plugin's schema).
  template <class T>
  T get(const std::string& key) const {
    const Entry& e = entry(key);
    if constexpr (std::is_same_v<T, int>) {
      return static_cast<int>(as<std::int64_t>(key, e));
    } else if constexpr (std::is_same_v<T, double>) {
      if (auto* i = std::get_if<std::int64_t>(&e.value)) return static_cast<double>(*i);
      return as<double>(key, e);
    } else if constexpr (std::is_same_v<T, std::vector<double>>) {
      if (auto* iv = std::get_if<std::vector<std::int64_t>>(&e.value))
        return std::vector<double>(iv->begin(), iv->end());
      return as<std::vector<double>>(key, e);
    } else {
      return as<T>(key, e);
    }
  }

  bool has(const std::string& key) const { return entries_.count(key) != 0; }
  const Entry& entry(const std::string& key) const {
    auto it = entries_.find(key);
    if (it == entries_.end())
      throw ConfigError(where_, section_ + "." + key,
                        "[" + section_ + "] has no key '" + key + "' (plugin asked for an undeclared key)");
    return it->second;
  }

  // A plugin refusing a value that passed the schema (e.g. a combination that cannot be stable)
  // raises this, so the user sees FILE:LINE:COL of the offending key.
  [[noreturn]] void fail(const std::string& key, const std::string& message) const {
    auto it = entries_.find(key);
    throw ConfigError(it == entries_.end() ? where_ : it->second.where, section_ + "." + key,
                      "[" + section_ + "] " + key + ": " + message);
  }

  void set(const std::string& key, Value v, SourceLocation where) {
    entries_[key] = Entry{std::move(v), std::move(where)};
  }
  const std::map<std::string, Entry>& entries() const { return entries_; }
  const std::string& section() const { return section_; }
  const SourceLocation& where() const { return where_; }

 private:
  template <class T>
  const T& as(const std::string& key, const Entry& e) const {
    if (auto* v = std::get_if<T>(&e.value)) return *v;
    throw ConfigError(e.where, section_ + "." + key,
                      "[" + section_ + "] " + key + " has the wrong type for this plugin");
  }

  std::string section_;
  SourceLocation where_;
  std::map<std::string, Entry> entries_;
};

}  // namespace rheo
