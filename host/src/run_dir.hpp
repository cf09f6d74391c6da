// The run directory: where `rheo run` puts resolved.toml and the runner's outputs.
#pragma once

#include <chrono>
#include <filesystem>
#include <string>

namespace rheo::host {

// runs/<scene name>-<UTC yyyymmddTHHMMSSZ> below `base`; characters other than letters, digits,
// '-', '_' and '.' in the name become '_'. A suffix -2, -3, ... avoids an existing folder.
std::filesystem::path default_run_dir(const std::filesystem::path& base, const std::string& scene_name,
                                      std::chrono::system_clock::time_point now);

// Creates `dir` (and parents). An existing non-empty directory is refused (rheo::Error naming it
// and --force) unless `force`; a path that exists and is not a directory is always refused.
void prepare_run_dir(const std::filesystem::path& dir, bool force);

// Writes `text` to dir/name atomically (a temporary file in `dir`, then rename).
void write_file_atomically(const std::filesystem::path& dir, const std::string& name, const std::string& text);

}  // namespace rheo::host
