// Run-directory outputs of the runner: CSV tables, checkpoints written atomically, gnuplot plots.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace rheo::host {

// A number for CSV: 12 significant digits, "nan"/"inf" spelled as such; empty for nullopt.
std::string csv_number(double v);

// A CSV file written row by row, flushed after each row so results so far survive a crash.
// The header is given once (on a fresh file); reopening for append keeps what is there.
class CsvWriter {
 public:
  CsvWriter() = default;
  // append: keep existing content (resume) and write the header only if the file is empty.
  void open(const std::filesystem::path& file, const std::vector<std::string>& header, bool append);
  bool is_open() const { return out_.is_open(); }
  void row(const std::vector<std::string>& cells);
  const std::vector<std::string>& header() const { return header_; }
  void close() { out_.close(); }

 private:
  std::ofstream out_;
  std::vector<std::string> header_;
};

// Checkpoints: <run_dir>/checkpoints/latest/{agent/, runner.txt}. A new checkpoint is built in a
// temporary folder and swapped in with renames; `previous` exists only between two renames,
// so a checkpoint killed at any moment leaves latest or previous complete.
struct CheckpointPaths {
  std::filesystem::path root, latest, previous;
  explicit CheckpointPaths(const std::filesystem::path& run_dir);
  // A fresh temporary folder below root.
  std::filesystem::path make_temp() const;
  // Swap a completed temporary folder in as latest.
  void commit(const std::filesystem::path& temp) const;
  // latest if complete, else previous; nullopt when there is none.
  std::optional<std::filesystem::path> find() const;
};

// Key-value state of the runner (one "key value" per line), written atomically.
using RunnerState = std::map<std::string, std::string>;
void write_state(const std::filesystem::path& file, const RunnerState& state);
RunnerState read_state(const std::filesystem::path& file);

// gnuplot on PATH?
bool have_gnuplot();
// Runs a gnuplot script; false (and a message in `error`) when it fails.
bool run_gnuplot(const std::string& script, const std::filesystem::path& script_file, std::string& error);

}  // namespace rheo::host
