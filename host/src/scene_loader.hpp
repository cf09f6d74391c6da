// Reading a TOML scene, validating it against the host's and the plugins' schemas before anything
// is constructed, and producing a ResolvedScene with every default filled in.
#pragma once

#include "plugin_loader.hpp"
#include "scene.hpp"

#include <rheo/errors.hpp>

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace rheo::host {

struct Diagnostic {
  SourceLocation where;
  std::string message;
  std::string str() const { return where.str() + ": error: " + message; }
};

// Every problem found in one pass over a scene. what() holds one "FILE:LINE:COL: error: ..." line
// per diagnostic.
class SceneError : public Error {
 public:
  explicit SceneError(std::vector<Diagnostic> diagnostics);
  const std::vector<Diagnostic>& diagnostics() const { return diagnostics_; }

 private:
  std::vector<Diagnostic> diagnostics_;
};

// `overrides` are "section.key=value" strings (--set); the value is TOML ("0.5", "[16,16,16]",
// "\"text\"") or, when it does not parse as TOML, a bare string ("lbm_cpu").
ResolvedScene load_scene(const std::filesystem::path& file, const std::vector<std::string>& overrides,
                         const PluginRegistry& plugins);

// The same from text in memory; `file_label` is what error locations name.
ResolvedScene load_scene_text(std::string_view text, const std::string& file_label,
                              const std::vector<std::string>& overrides, const PluginRegistry& plugins);

// "[min, max] unit", ">= min unit", "<= max unit", or "" without bounds; integer bounds of
// integer keys print as integers.
std::string range_text(const ParamSpec& p);
std::string format_bound(const ParamSpec& p, double bound);

// TOML text of one value (used for resolved.toml and `rheo plugins`).
std::string format_value(const Value& value);

// Levenshtein distance, and the candidate nearest to `word` when it is close enough to be a
// plausible typo (empty otherwise).
std::size_t edit_distance(std::string_view a, std::string_view b);
std::string nearest_match(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace rheo::host
