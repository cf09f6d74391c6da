// The `rheo` executable's error paths, run as a subprocess: each test asserts the exit code and
// the message (FILE:LINE:COL, the offending key or name, the valid choices, the nearest match).
// Plugins come only from the fixture folders (RHEO_NO_DEFAULT_PLUGIN_PATH=1), so the tests do
// not depend on which real plugins are built.
#include <rheo/api.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;

namespace {

struct Result {
  int code = -1;
  std::string output;  // stdout and stderr together
};

Result run(const std::string& arguments) {
  const std::string command = std::string("RHEO_NO_DEFAULT_PLUGIN_PATH=1 RHEO_PLUGIN_PATH= '") + RHEO_EXE + "' " +
                              arguments + " 2>&1";
  Result r;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buffer{};
  std::size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) r.output.append(buffer.data(), n);
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string fixtures() { return std::string(" --plugin-path '") + FIXTURE_PLUGIN_DIR + "'"; }

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("rheo-cli-" + std::string(info->name()) + "-" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Writes a scene and returns its path.
  std::string scene(const std::string& text, const std::string& name = "scene.toml") {
    const fs::path file = dir_ / name;
    std::ofstream(file) << text;
    return file.string();
  }

  fs::path dir_;
};

// A valid scene with the fixture task (its required key set).
const char* kValidScene = R"([scene]
name = "probe"

[task]
plugin = "schema_probe"
target = 1.5
)";

TEST_F(Cli, ValidSceneChecksWithExitZero) {
  const auto file = scene(kValidScene);
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("ok (task = schema_probe)"), std::string::npos) << r.output;
}

TEST_F(Cli, ResolvedSceneFillsDefaultsAndChecksAgain) {
  const auto file = scene(kValidScene);
  const auto r = run("check --print-resolved " + file + fixtures());
  ASSERT_EQ(r.code, 0) << r.output;
  // Defaults written with their units; the written value kept.
  EXPECT_NE(r.output.find("gain = 1.0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("[1/s]"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("target = 1.5"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("mode = \"fast\""), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("cells = [4, 4, 4]"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("[output]"), std::string::npos) << r.output;
  // The resolved scene is itself a valid scene with the same values.
  const auto again = scene(r.output, "resolved.toml");
  const auto r2 = run("check --print-resolved " + again + fixtures());
  EXPECT_EQ(r2.code, 0) << r2.output;
  EXPECT_NE(r2.output.find("target = 1.5"), std::string::npos) << r2.output;
}

TEST_F(Cli, TomlSyntaxErrorNamesLineAndColumn) {
  const auto file = scene("[scene]\nname = \"x\"\n[task\nplugin = 1\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":3:6: error: TOML syntax error"), std::string::npos) << r.output;
}

TEST_F(Cli, UnknownSectionListsSectionsAndNearestMatch) {
  const auto file = scene("[scene]\nname = \"x\"\n\n[flud]\nplugin = \"lbm_cpu\"\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":4:2: error: unknown section [flud]; did you mean [fluid]?"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("valid sections: [scene], [run], [flow], [output], [fluid], [coupler], [body], [task], [agent]"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, UnknownKeyNamesNearestMatchAndValidKeys) {
  const auto file = scene(std::string(kValidScene) + "gian = 2.0\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":7:1: error: unknown key 'gian' in [task] (plugin 'schema_probe'); did you mean 'gain'?"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("valid keys: gain, count, mode, enabled, weights, cells, tags, target"), std::string::npos)
      << r.output;
}

TEST_F(Cli, UnknownHostKeyNamesNearestMatch) {
  const auto file = scene("[run]\nepisodse = 3\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":2:1: error: unknown key 'episodse' in [run]; did you mean 'episodes'?"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, WrongTypeNamesExpectedAndFound) {
  const auto file = scene(std::string(kValidScene) + "count = \"three\"\nenabled = 1\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":7:9: error: [task] count must be an integer (1), not the string \"three\""),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find(file + ":8:11: error: [task] enabled must be a boolean (true or false), not the integer 1"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, WrongElementTypeInList) {
  const auto file = scene(std::string(kValidScene) + "cells = [4, 4.5, 4]\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":7:9: error: [task] cells must be an array of 3 integers (1), but an element is the float 4.5"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, WrongListLengthNamesTheLength) {
  // cells declares length 3; weights declares none, so any number of elements passes.
  const auto file = scene(std::string(kValidScene) + "cells = [4, 4]\nweights = [0.5, 0.25, 0.125]\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":7:9: error: [task] cells must be an array of 3 integers (1), not 2 elements"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(r.output.find("weights"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("1 error"), std::string::npos) << r.output;

  const auto set = run("check " + scene(kValidScene, "valid.toml") + fixtures() + " --set 'task.cells=[1,2,3,4]'");
  EXPECT_EQ(set.code, 1);
  EXPECT_NE(set.output.find("[task] cells must be an array of 3 integers (1), not 4 elements"), std::string::npos)
      << set.output;
}

TEST_F(Cli, OutOfRangeNamesTheRange) {
  const auto file = scene(std::string(kValidScene) + "gain = 11.0\nweights = [0.5, 1.5]\ncount = 0\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":7:8: error: [task] gain = 11.0 is out of range: valid range [0.0, 10.0] 1/s"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find(file + ":8:11: error: [task] weights = 1.5 (an element) is out of range: valid range [0.0, 1.0]"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find(file + ":9:9: error: [task] count = 0 is out of range: valid range >= 1"), std::string::npos)
      << r.output;
}

TEST_F(Cli, NotAChoiceListsChoicesAndNearestMatch) {
  const auto file = scene(std::string(kValidScene) + "mode = \"slwo\"\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":7:8: error: [task] mode = \"slwo\" is not one of the valid choices: fast, slow, "
                                 "careful; did you mean \"slow\"?"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, MissingRequiredKeyNamesKeyAndSection) {
  const auto file = scene("[scene]\nname = \"x\"\n\n[task]\nplugin = \"schema_probe\"\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":4:1: error: [task] (plugin 'schema_probe') is missing the required key 'target' (a "
                                 "number, m: a required real)"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, MissingPluginKeyListsPluginsOfThatKind) {
  const auto file = scene("[task]\ntarget = 1.0\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":1:1: error: [task] has no 'plugin' key: write plugin = \"NAME\"; task plugins "
                                 "found: schema_probe"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, UnknownPluginNamesNearestMatchAndPluginsOfThatKind) {
  const auto file = scene("[task]\nplugin = \"schema_prob\"\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":2:10: error: unknown task plugin 'schema_prob'; did you mean 'schema_probe'? task "
                                 "plugins found: schema_probe"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, PluginOfTheWrongKindIsRefused) {
  const auto file = scene("[fluid]\nplugin = \"schema_probe\"\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":2:10: error: plugin 'schema_probe' is a task plugin, not a fluid plugin, so it "
                                 "cannot go in [fluid]; no fluid plugins were found on the plugin path"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, PathAsPluginNameIsRefused) {
  const auto lib = std::string(FIXTURE_PLUGIN_DIR) + "/librheo_schema_probe.so";
  const auto file = scene("[task]\nplugin = \"" + lib + "\"\ntarget = 1.0\n");
  const auto r = run("check " + file + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":2:10: error: [task] plugin = \"" + lib +
                          "\": plugin names are names, not paths: '" + lib + "' contains a path separator"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("task plugins found: schema_probe"), std::string::npos) << r.output;
}

TEST_F(Cli, AllErrorsInOnePass) {
  const auto file = scene("[scene]\nnmae = \"x\"\n[run]\nmode = \"fast\"\n[task]\nplugin = \"schema_probe\"\ngain = -1.0\n");
  const auto r = run("check " + file + fixtures() + " --set run.episodes=0");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(file + ":2:1: error: unknown key 'nmae' in [scene]; did you mean 'name'?"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find(file + ":4:8: error: [run] mode = \"fast\" is not one of the valid choices"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find(file + ":5:1: error: [task] (plugin 'schema_probe') is missing the required key 'target'"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find(file + ":7:8: error: [task] gain = -1.0 is out of range"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--set: error: [run] episodes = 0 is out of range: valid range >= 1"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("5 errors"), std::string::npos) << r.output;
}

TEST_F(Cli, SetOverridesAreValidatedAndApplied) {
  const auto file = scene(kValidScene);
  auto r = run("check --print-resolved " + file + fixtures() + " --set task.gain=2.5 --set 'task.mode=slow' --set task.cells=[8,8,8]");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("gain = 2.5"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("mode = \"slow\""), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("cells = [8, 8, 8]"), std::string::npos) << r.output;
  r = run("check " + file + fixtures() + " --set task.gian=2.5 --set nodot=1 --set flud.x=1");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("--set: error: unknown key 'gian' in [task] (plugin 'schema_probe'); did you mean 'gain'?"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("--set: error: 'nodot=1' is not of the form section.key=value"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--set: error: unknown section [flud]; did you mean [fluid]?"), std::string::npos) << r.output;
}

TEST_F(Cli, MissingSceneFile) {
  const auto r = run("check " + (dir_ / "nope.toml").string() + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find((dir_ / "nope.toml").string() + ": error: scene file does not exist"), std::string::npos)
      << r.output;
}

TEST_F(Cli, AbiMismatchIsRefusedWithExpectedAndFound) {
  const auto r = run(std::string("plugins --plugin-path '") + BADABI_PLUGIN_DIR + "'");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(std::string(BADABI_PLUGIN_DIR) +
                          "/librheo_badabi.so: error: plugin API version mismatch: expected " +
                          std::to_string(rheo::kApiVersion) + ", found 999"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("found 'rheo-api-999;"), std::string::npos) << r.output;
  // A scene is refused too, even one that does not use the library.
  const auto file = scene(kValidScene);
  const auto r2 = run("check " + file + fixtures() + " --plugin-path '" + BADABI_PLUGIN_DIR + "'");
  EXPECT_EQ(r2.code, 1);
  EXPECT_NE(r2.output.find("expected " + std::to_string(rheo::kApiVersion) + ", found 999"), std::string::npos)
      << r2.output;
}

TEST_F(Cli, DuplicatePluginNameNamesBothLibraries) {
  const auto r = run(std::string("plugins --plugin-path '") + TWIN_PLUGIN_DIR + "'");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("error: plugin 'twin' is registered by both " + std::string(TWIN_PLUGIN_DIR) +
                          "/librheo_twin_a.so and " + TWIN_PLUGIN_DIR + "/librheo_twin_b.so"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, LibraryWithoutHandshakeIsRefused) {
  const auto r = run(std::string("plugins --plugin-path '") + NOT_A_PLUGIN_DIR + "'");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(std::string(NOT_A_PLUGIN_DIR) + "/librheo_not_a_plugin.so: error: not a Rheo plugin library"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, MissingPluginPathDirectory) {
  const auto r = run("plugins --plugin-path '" + (dir_ / "none").string() + "'");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("error: --plugin-path '" + (dir_ / "none").string() + "' is not a directory"),
            std::string::npos)
      << r.output;
}

TEST_F(Cli, PluginsJsonIsValidAndComplete) {
  const auto command = std::string("RHEO_NO_DEFAULT_PLUGIN_PATH=1 '") + RHEO_EXE + "' plugins --json" + fixtures();
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string text;
  std::array<char, 4096> buffer{};
  std::size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) text.append(buffer.data(), n);
  ASSERT_EQ(WEXITSTATUS(pclose(pipe)), 0);
  const auto doc = nlohmann::json::parse(text);  // throws (fails the test) on invalid JSON
  ASSERT_EQ(doc["plugins"].size(), 1u);
  const auto& probe = doc["plugins"][0];
  EXPECT_EQ(probe["name"], "schema_probe");
  EXPECT_EQ(probe["kind"], "task");
  EXPECT_EQ(probe["api_version"], rheo::kApiVersion);
  EXPECT_NE(probe["library"].get<std::string>().find("librheo_schema_probe.so"), std::string::npos);
  ASSERT_EQ(probe["parameters"].size(), 8u);
  const auto& gain = probe["parameters"][0];
  EXPECT_EQ(gain["name"], "gain");
  EXPECT_EQ(gain["type"], "real");
  EXPECT_EQ(gain["unit"], "1/s");
  EXPECT_EQ(gain["default"], 1.0);
  EXPECT_EQ(gain["min"], 0.0);
  EXPECT_EQ(gain["max"], 10.0);
  EXPECT_EQ(gain["doc"], "a bounded real");
  EXPECT_TRUE(gain["length"].is_null());
  EXPECT_EQ(probe["parameters"][5]["name"], "cells");
  EXPECT_EQ(probe["parameters"][5]["length"], 3);
  EXPECT_TRUE(probe["parameters"][4]["length"].is_null());  // weights: any number of elements
  const auto& mode = probe["parameters"][2];
  EXPECT_EQ(mode["choices"], nlohmann::json::array({"fast", "slow", "careful"}));
  const auto& target = probe["parameters"][7];
  EXPECT_EQ(target["required"], true);
  EXPECT_TRUE(target["default"].is_null());
}

TEST_F(Cli, ExistingRunDirectoryIsRefusedWithoutForce) {
  const auto file = scene(kValidScene);
  const fs::path out = dir_ / "run";
  fs::create_directories(out);
  std::ofstream(out / "episodes.csv") << "from an earlier run\n";
  const auto r = run("run " + file + fixtures() + " --out " + out.string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("error: run directory '" + out.string() + "' already exists and is not empty"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("--force"), std::string::npos) << r.output;
  std::ifstream in(out / "episodes.csv");
  std::string kept;
  std::getline(in, kept);
  EXPECT_EQ(kept, "from an earlier run");
  // With --force the directory is accepted (the run then fails later: the fixture cannot be built).
  const auto forced = run("run " + file + fixtures() + " --out " + out.string() + " --force");
  EXPECT_EQ(forced.output.find("already exists"), std::string::npos) << forced.output;
}

TEST_F(Cli, ResumeNeedsARunDirectory) {
  auto r = run("run --resume " + (dir_ / "none").string() + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("no such run directory"), std::string::npos) << r.output;
  r = run("run --resume " + dir_.string() + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("holds no resolved.toml"), std::string::npos) << r.output;
}

TEST_F(Cli, BenchValidatesThePluginName) {
  const auto r = run("bench fluid --plugin lbm_cpx --cells 8,8,8 --steps 1" + fixtures());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("--plugin: error: unknown fluid plugin 'lbm_cpx' (no fluid plugins were found on the plugin path)"),
            std::string::npos)
      << r.output;
  const auto wrong_kind = run("bench fluid --plugin schema_probe --cells 8,8,8 --steps 1" + fixtures());
  EXPECT_EQ(wrong_kind.code, 1);
  EXPECT_NE(wrong_kind.output.find("--plugin: error: 'schema_probe' is a task plugin, not a fluid plugin"), std::string::npos)
      << wrong_kind.output;
  const auto bad_cells = run("bench fluid --plugin lbm_cpu --cells 8,8 --steps 1" + fixtures());
  EXPECT_EQ(bad_cells.code, 1);
  EXPECT_NE(bad_cells.output.find("--cells 8,8: expected three positive integers"), std::string::npos)
      << bad_cells.output;
}

TEST_F(Cli, HelpAndVersion) {
  auto r = run("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.output.find("rheo 0."), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("plugin API " + std::to_string(rheo::kApiVersion)), std::string::npos) << r.output;
  for (const char* command : {"--help", "run --help", "check --help", "plugins --help", "bench fluid --help"}) {
    r = run(command);
    EXPECT_EQ(r.code, 0) << command << "\n" << r.output;
    EXPECT_NE(r.output.find("Usage"), std::string::npos) << command << "\n" << r.output;
  }
  r = run("");
  EXPECT_NE(r.code, 0);  // a command is required
}

}  // namespace
