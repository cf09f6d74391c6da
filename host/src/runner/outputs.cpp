#include "outputs.hpp"

#include <rheo/errors.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include <unistd.h>

namespace fs = std::filesystem;

namespace rheo::host {

std::string csv_number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.12g", v);
  return buf;
}

void CsvWriter::open(const fs::path& file, const std::vector<std::string>& header, bool append) {
  const bool had_content = append && fs::exists(file) && fs::file_size(file) > 0;
  out_.open(file, append ? std::ios::app : std::ios::trunc);
  if (!out_) throw Error("cannot write " + file.string());
  header_ = header;
  if (!had_content) row(header);
}

void CsvWriter::row(const std::vector<std::string>& cells) {
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (i) out_ << ',';
    out_ << cells[i];
  }
  out_ << '\n';
  out_.flush();
}

CheckpointPaths::CheckpointPaths(const fs::path& run_dir)
    : root(run_dir / "checkpoints"), latest(root / "latest"), previous(root / "previous") {}

fs::path CheckpointPaths::make_temp() const {
  fs::create_directories(root);
  static std::atomic<int> counter{0};
  const auto now = std::chrono::steady_clock::now().time_since_epoch().count();
  fs::path temp = root / (".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(now) + "-" +
                          std::to_string(counter++));
  fs::remove_all(temp);
  fs::create_directories(temp);
  return temp;
}

void CheckpointPaths::commit(const fs::path& temp) const {
  // A complete checkpoint carries runner.txt, written last.
  if (!fs::exists(temp / "runner.txt")) throw Error("checkpoint " + temp.string() + " is incomplete");
  fs::remove_all(previous);
  if (fs::exists(latest)) fs::rename(latest, previous);
  fs::rename(temp, latest);
  fs::remove_all(previous);
}

std::optional<fs::path> CheckpointPaths::find() const {
  if (fs::exists(latest / "runner.txt")) return latest;
  if (fs::exists(previous / "runner.txt")) return previous;
  return std::nullopt;
}

void write_state(const fs::path& file, const RunnerState& state) {
  const fs::path temp = file.string() + ".tmp";
  {
    std::ofstream out(temp, std::ios::trunc);
    for (const auto& [k, v] : state) out << k << ' ' << v << '\n';
    out.flush();
    if (!out) throw Error("cannot write " + temp.string());
  }
  fs::rename(temp, file);
}

RunnerState read_state(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw Error("cannot read " + file.string());
  RunnerState s;
  std::string line;
  while (std::getline(in, line)) {
    const auto space = line.find(' ');
    if (space == std::string::npos) continue;
    s[line.substr(0, space)] = line.substr(space + 1);
  }
  return s;
}

bool have_gnuplot() { return std::system("command -v gnuplot > /dev/null 2>&1") == 0; }

bool run_gnuplot(const std::string& script, const fs::path& script_file, std::string& error) {
  {
    std::ofstream out(script_file, std::ios::trunc);
    out << script;
  }
  const std::string cmd = "gnuplot '" + script_file.string() + "' 2> '" + script_file.string() + ".log'";
  if (std::system(cmd.c_str()) != 0) {
    std::ifstream log(script_file.string() + ".log");
    std::stringstream s;
    s << log.rdbuf();
    error = s.str();
    return false;
  }
  fs::remove(script_file.string() + ".log");
  return true;
}

}  // namespace rheo::host
