// The scene loader in process: nearest-match rules, value formatting, defaults and locations.
#include "scene_loader.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <sstream>

using namespace rheo;
using namespace rheo::host;

TEST(EditDistance, KnownValues) {
  EXPECT_EQ(edit_distance("kitten", "sitting"), 3u);  // the textbook example
  EXPECT_EQ(edit_distance("", "abc"), 3u);
  EXPECT_EQ(edit_distance("same", "same"), 0u);
  EXPECT_EQ(edit_distance("visocity", "viscosity"), 2u);  // a transposition costs two edits
}

TEST(NearestMatch, TyposMatchAndUnrelatedWordsDoNot) {
  const std::vector<std::string> keys = {"viscosity", "cells", "dx", "boundary_x_min"};
  EXPECT_EQ(nearest_match("visocity", keys), "viscosity");
  EXPECT_EQ(nearest_match("cell", keys), "cells");
  EXPECT_EQ(nearest_match("boundary_xmin", keys), "boundary_x_min");
  EXPECT_EQ(nearest_match("temperature", keys), "");  // nothing plausible: no suggestion
  EXPECT_EQ(nearest_match("ab", {"xy"}), "");          // every letter different: not a typo
}

TEST(FormatValue, TomlSyntaxThatParsesBack) {
  EXPECT_EQ(format_value(Value{1.0}), "1.0");  // a float stays a float in TOML
  EXPECT_EQ(format_value(Value{0.1}), "0.1");  // shortest round-trip form
  EXPECT_EQ(format_value(Value{1e-6}), "1e-06");
  EXPECT_EQ(format_value(Value{std::numeric_limits<double>::infinity()}), "inf");
  EXPECT_EQ(format_value(Value{std::int64_t{-3}}), "-3");
  EXPECT_EQ(format_value(Value{std::string("a\"b\\c\n")}), "\"a\\\"b\\\\c\\n\"");
  EXPECT_EQ(format_value(Value{std::vector<std::int64_t>{1, 2}}), "[1, 2]");
  EXPECT_EQ(format_value(Value{std::vector<std::string>{}}), "[]");
}

namespace {
PluginRegistry registry_with_probe() {
  Registry r;
  Schema s;
  s.real("gain", "1/s", 1.0, "gain").range(0.0, 10.0);
  s.strings("names", {}, "names");
  r.add<Task>("probe", "in-process probe", s,
              [](const Config&, const Context&) -> std::unique_ptr<Task> { throw Error("not constructible"); });
  PluginRegistry plugins;
  plugins.add_static(r, "<test>");
  return plugins;
}
}  // namespace

TEST(LoadScene, DefaultsCarryTheSectionLocationAndWrittenValuesTheirOwn) {
  const auto plugins = registry_with_probe();
  const auto scene = load_scene_text("[scene]\nname = \"n\"\n\n[task]\nplugin = \"probe\"\ngain = 3\n", "s.toml", {}, plugins);
  const auto& task = scene.find("task")->config;
  EXPECT_EQ(task.get<double>("gain"), 3.0);  // an integer where a real is declared becomes a real
  EXPECT_EQ(task.entry("gain").where.str(), "s.toml:6:8");
  EXPECT_EQ(task.entry("names").where.str(), "s.toml:4:1");
  EXPECT_TRUE(task.get<std::vector<std::string>>("names").empty());
  // Host sections are present even when not written.
  EXPECT_EQ(scene.host("run").get<std::string>("mode"), "simulate");
  EXPECT_EQ(scene.find("task")->plugin->name, "probe");
  EXPECT_EQ(scene.find("fluid"), nullptr);
}

TEST(LoadScene, ResolvedTomlLoadsBackToTheSameValues) {
  const auto plugins = registry_with_probe();
  const auto first = load_scene_text("[task]\nplugin = \"probe\"\ngain = 0.1\nnames = [\"x\", \"y\"]\n[flow]\nspeeds = [0.05, 0.1]\n",
                                     "a.toml", {"run.episodes=7"}, plugins);
  const auto second = load_scene_text(first.resolved_toml, "resolved.toml", {}, plugins);
  // Same keys and values; only the "(default)" notes differ (everything is written the second time).
  auto values_only = [](const std::string& toml) {
    std::string out, line;
    std::istringstream in(toml);
    while (std::getline(in, line))
      if (!line.starts_with("#")) out += line.substr(0, line.find("  #")) + "\n";
    return out;
  };
  EXPECT_EQ(values_only(second.resolved_toml), values_only(first.resolved_toml));
  EXPECT_EQ(second.host("run").get<int>("episodes"), 7);
  EXPECT_EQ(second.find("task")->config.get<double>("gain"), 0.1);
  EXPECT_EQ(second.host("flow").get<std::vector<double>>("speeds"), (std::vector<double>{0.05, 0.1}));
}

TEST(LoadScene, NestedTablesAndTopLevelKeysAreRefused) {
  const auto plugins = registry_with_probe();
  try {
    load_scene_text("stray = 1\n[task]\nplugin = \"probe\"\ngain.x = 1\n", "n.toml", {}, plugins);
    FAIL() << "expected a SceneError";
  } catch (const SceneError& e) {
    ASSERT_EQ(e.diagnostics().size(), 2u) << e.what();
    EXPECT_EQ(e.diagnostics()[0].str(), "n.toml:1:1: error: key 'stray' is outside any section; every key belongs to a "
                                        "section such as [scene] or [fluid]");
    EXPECT_NE(e.diagnostics()[1].message.find("[task] gain is a table; scene keys are flat"), std::string::npos)
        << e.what();
  }
}

// Regression for the crashes tests/fuzz found (TOML++ 3.3 reaches __builtin_unreachable on
// some non-ASCII code points where it tests for whitespace; scene_loader.cpp
// toml_whitespace_test_unsafe()): outside strings and comments refused before parsing, with a
// location; in comments and strings kept with their values (the parser gets \uXXXX escapes).
TEST(LoadScene, NonAsciiOutsideStringsIsRefusedBeforeParsing) {
  const auto plugins = registry_with_probe();
  // é U+00E9, µ U+00B5, ü U+00FC are among the code points the parser mishandles; 中 U+4E2D is not.
  const auto ok = load_scene_text("# R\xC3\xA9ynolds number \xC3\xBC" "ber alles\n[scene]\nname = \"fisch-\xC3\xA9\xE4\xB8\xAD\"\n"
                                  "description = '''\xC2\xB5\n'''\n",
                                  "u.toml", {}, plugins);
  EXPECT_EQ(ok.host("scene").get<std::string>("name"), "fisch-\xC3\xA9\xE4\xB8\xAD");
  EXPECT_EQ(ok.host("scene").get<std::string>("description"), "\xC2\xB5\n");
  // A literal string keeps backslashes and quotes when it is rewritten as a basic string.
  const auto literal = load_scene_text("[scene]\nname = 'C:\\dir \"\xC3\xA9\"'\n", "u.toml", {}, plugins);
  EXPECT_EQ(literal.host("scene").get<std::string>("name"), "C:\\dir \"\xC3\xA9\"");
  // After a line-ending backslash the parser skips whitespace with the failing test: escaped.
  const auto continued = load_scene_text("[scene]\ndescription = \"\"\"a\\\n  \xC3\xA9\"\"\"\n", "u.toml", {}, plugins);
  EXPECT_EQ(continued.host("scene").get<std::string>("description"), "a\xC3\xA9");
  // --set: a value the parser may not see is taken as the bare text.
  const auto set = load_scene_text("[scene]\n", "u.toml", {"scene.description=\xC3\xA9t\xC3\xA9"}, plugins);
  EXPECT_EQ(set.host("scene").get<std::string>("description"), "\xC3\xA9t\xC3\xA9");
  for (const std::string& bad : {std::string("[flow]\nspeeds = [0.0, 0.0\xCB\xAA]\n"), std::string("[s\xEF\xB8\xBFx]\n"),
                                 // the fuzz input of 2026-12-25: a literal string the parser does not see open
                                 std::string("#low]\nspeeds =0['''\"\"0.0\xCB\xAA\ndirecti3.s  &''\"\"0.\xFF\xFF\xFF\xFF\xFF\xFF"
                                             "\xFF\xFF" "cti3= [\"a\", \"b\"]\n"),
                                 std::string("[scene]\nname = \"a\\\xC3\xA9\"\n")}) {
    try {
      load_scene_text(bad, "u.toml", {}, plugins);
      FAIL() << "accepted: " << bad;
    } catch (const SceneError& e) {
      ASSERT_GE(e.diagnostics().size(), 1u);
      EXPECT_GT(e.diagnostics()[0].where.line, 0u) << e.what();
    }
  }
}
