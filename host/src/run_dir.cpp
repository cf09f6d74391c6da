#include "run_dir.hpp"

#include <rheo/errors.hpp>

#include <ctime>
#include <fstream>

namespace fs = std::filesystem;

namespace rheo::host {

fs::path default_run_dir(const fs::path& base, const std::string& scene_name,
                         std::chrono::system_clock::time_point now) {
  std::string safe;
  for (char c : scene_name) {
    const bool plain = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
                       c == '_' || c == '.';
    safe += plain ? c : '_';
  }
  if (safe.empty() || safe == "." || safe == "..") safe = "scene";
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  std::tm utc{};
  gmtime_r(&t, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &utc);
  const fs::path first = base / "runs" / (safe + "-" + stamp);
  fs::path dir = first;
  std::error_code ec;
  for (int n = 2; fs::exists(dir, ec); ++n) dir = first.string() + "-" + std::to_string(n);
  return dir;
}

void prepare_run_dir(const fs::path& dir, bool force) {
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec))
      throw Error("error: run directory '" + dir.string() + "' exists and is not a directory");
    if (!fs::is_empty(dir, ec) && !force)
      throw Error("error: run directory '" + dir.string() +
                  "' already exists and is not empty; choose another --out, or pass --force to write into it "
                  "(files of the earlier run are overwritten)");
    return;
  }
  fs::create_directories(dir, ec);
  if (ec) throw Error("error: cannot create run directory '" + dir.string() + "': " + ec.message());
}

void write_file_atomically(const fs::path& dir, const std::string& name, const std::string& text) {
  const fs::path target = dir / name;
  const fs::path temporary = dir / ("." + name + ".tmp");
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw Error("error: cannot write '" + temporary.string() + "'");
  }
  std::error_code ec;
  fs::rename(temporary, target, ec);
  if (ec) throw Error("error: cannot write '" + target.string() + "': " + ec.message());
}

}  // namespace rheo::host
