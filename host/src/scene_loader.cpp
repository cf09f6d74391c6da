#include "scene_loader.hpp"

#include <rheo/api.hpp>

#include <toml++/toml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>
#include <tuple>

namespace fs = std::filesystem;

namespace rheo::host {

SceneError::SceneError(std::vector<Diagnostic> diagnostics)
    : Error([&] {
        std::string text;
        for (const auto& d : diagnostics) {
          if (!text.empty()) text += "\n";
          text += d.str();
        }
        return text;
      }()),
      diagnostics_(std::move(diagnostics)) {}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0u : 1u)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::string nearest_match(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_distance = std::string::npos;
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(word, c);
    if (d < best_distance) best_distance = d, best = c;
  }
  // Close enough to be a typo: a third of the word, at least 2 edits, never the whole word.
  const std::size_t limit = std::max<std::size_t>(2, word.size() / 3);
  if (best.empty() || best_distance > limit || best_distance >= std::max(word.size(), best.size())) return {};
  return best;
}

namespace {

std::string format_double(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buffer[64];
  auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  std::string s(buffer, ec == std::errc() ? end : buffer);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";  // a TOML float, not an integer
  return s;
}

std::string quote(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char hex[8];
          std::snprintf(hex, sizeof hex, "\\u%04x", unsigned(c));
          out += hex;
        } else {
          out += ch;
        }
    }
  }
  return out + "\"";
}

template <class T, class F>
std::string join_list(const std::vector<T>& items, F&& format) {
  std::string out = "[";
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i) out += ", ";
    out += format(items[i]);
  }
  return out + "]";
}

std::string join(const std::vector<std::string>& items, const std::string& separator = ", ") {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i) out += separator;
    out += items[i];
  }
  return out;
}

}  // namespace

std::string format_bound(const ParamSpec& p, double bound) {
  const bool integral = p.type == ParamType::Int || p.type == ParamType::IntList;
  if (integral && std::isfinite(bound) && std::abs(bound) < 9e15 && bound == std::floor(bound))
    return std::to_string(static_cast<std::int64_t>(bound));
  return format_double(bound);
}

std::string range_text(const ParamSpec& p) {
  std::string text;
  if (p.min && p.max) {
    text = "[";
    text += format_bound(p, *p.min);
    text += ", ";
    text += format_bound(p, *p.max);
    text += "]";
  } else if (p.min) {
    text = ">= ";
    text += format_bound(p, *p.min);
  } else if (p.max) {
    text = "<= ";
    text += format_bound(p, *p.max);
  } else {
    return text;
  }
  if (!p.unit.empty() && p.unit != "1") {
    text += " ";
    text += p.unit;
  }
  return text;
}

std::string format_value(const Value& value) {
  struct Visitor {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const { return format_double(d); }
    std::string operator()(const std::string& s) const { return quote(s); }
    std::string operator()(const std::vector<double>& v) const { return join_list(v, format_double); }
    std::string operator()(const std::vector<std::int64_t>& v) const {
      return join_list(v, [](std::int64_t i) { return std::to_string(i); });
    }
    std::string operator()(const std::vector<std::string>& v) const { return join_list(v, quote); }
  };
  return std::visit(Visitor{}, value);
}

namespace {

SourceLocation location(const std::string& file, const toml::source_region& region) {
  return SourceLocation{file, region.begin.line, region.begin.column};
}

std::string describe(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "the string " + quote(node.as_string()->get());
    case toml::node_type::integer: return "the integer " + std::to_string(node.as_integer()->get());
    case toml::node_type::floating_point: return "the float " + format_double(node.as_floating_point()->get());
    case toml::node_type::boolean: return node.as_boolean()->get() ? "the boolean true" : "the boolean false";
    case toml::node_type::date:
    case toml::node_type::time:
    case toml::node_type::date_time: return "a date/time";
    default: return "nothing";
  }
}

std::string expected_type(const ParamSpec& p) {
  switch (p.type) {
    case ParamType::Bool: return "a boolean (true or false)";
    case ParamType::Int: return "an integer";
    case ParamType::Real: return "a number";
    case ParamType::String: return "a string";
    case ParamType::RealList:
    case ParamType::IntList:
    case ParamType::StringList: {
      const char* elements = p.type == ParamType::RealList ? "numbers" : p.type == ParamType::IntList ? "integers" : "strings";
      return "an array of " + (p.length ? std::to_string(p.length) + " " : std::string()) + elements;
    }
  }
  return "?";
}

// One key of one section as written (in the file or with --set).
struct RawEntry {
  std::string key;
  const toml::node* node = nullptr;
  SourceLocation key_where;
  SourceLocation value_where;
};

struct RawSection {
  std::string name;
  SourceLocation where;
  std::vector<RawEntry> entries;  // in order of appearance; an override replaces in place

  RawEntry* find(const std::string& key) {
    for (auto& e : entries)
      if (e.key == key) return &e;
    return nullptr;
  }
};

// TOML++ 3.3's is_non_ascii_horizontal_whitespace() (toml++/impl/unicode_autogenerated.h) reaches
// __builtin_unreachable() for the code points this returns true for (its lookup table misses them:
// U+00A1-U+0499, U+2D6E-U+3167, U+FB06-U+FEFE, less its three whitespace characters), and the
// parser asks it about a character wherever whitespace may come: between tokens, after values,
// after a line-ending backslash in a """string""" (found by tests/fuzz, several times). The same
// arithmetic as that function, so exactly its failing inputs.
bool toml_whitespace_test_unsafe(char32_t c) {
  if (c < 0xA0 || c > 0xFEFF || c == 0xA0 || c == 0x3000 || c == 0xFEFF) return false;
  const std::uint64_t child = (std::uint64_t(c) - 0xA0u) / 0x3FAu;
  if ((std::uint64_t(1) << child) & 0x7FFFFFFFFFFFF75Eull) return false;
  return child != 5 && child != 7;
}

// One UTF-8 sequence at text[i]: its code point and length; length 1 and U+FFFD for a malformed
// one (passed through: the parser refuses malformed UTF-8 itself).
char32_t decode_utf8(std::string_view text, std::size_t i, std::size_t& length) {
  const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(text[k]); };
  const unsigned char b0 = byte(i);
  length = b0 >= 0xF0 ? 4 : b0 >= 0xE0 ? 3 : b0 >= 0xC0 ? 2 : 1;
  if (length == 1 || i + length > text.size()) return length = 1, U'\uFFFD';
  char32_t c = b0 & (0x7F >> length);
  for (std::size_t k = 1; k < length; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return length = 1, U'\uFFFD';
    c = (c << 6) | (byte(i + k) & 0x3F);
  }
  return c;
}

std::string unicode_escape(char32_t c) {
  char buf[12];
  std::snprintf(buf, sizeof buf, "\\u%04X", unsigned(c));
  return buf;
}

// The scene text as TOML++ can safely parse it (into `safe`), or the diagnostic that refuses it.
// No code point of toml_whitespace_test_unsafe() reaches the parser: inside "basic strings" they
// become \uXXXX escapes, a 'literal string' holding one becomes the basic string of the same value,
// in comments they become '?'. Outside strings and comments TOML allows no non-ASCII at all, so any
// there is refused here with its location. The scan follows TOML's string and comment syntax;
// where it misreads malformed input the parser reports the syntax error, and still sees no unsafe
// code point. The parser's columns shift on a line where a character was escaped.
std::optional<Diagnostic> parser_safe_text(std::string_view text, const std::string& file, std::string& safe) {
  enum class State { Normal, Comment, Basic, Literal, MultiBasic, MultiLiteral } state = State::Normal;
  safe.clear();
  safe.reserve(text.size() + 16);
  std::uint32_t line = 1, column = 1;
  bool after_continuation = false;  // in a """string""", inside the whitespace after a line-ending '\'
  // A quote opens a string only where TOML can start one; in a malformed `x = 0"...` the parser
  // reads a number, not a string (found by tests/fuzz). `last`: the last character outside
  // strings, blanks skipped.
  char last = '\n';
  auto string_may_start = [&] {
    return last == '\n' || last == '=' || last == '[' || last == ',' || last == '{';  // not '.': `0."""` (fuzz)
  };
  // The literal string being read: where its opening delimiter starts in `safe`, where its
  // content starts in `text`, and whether it holds an unsafe code point (then it is rewritten).
  std::size_t literal_out = 0, literal_in = 0;
  bool literal_unsafe = false;
  auto rewrite_literal = [&](std::size_t content_end, bool closed) {
    const bool multi = state == State::MultiLiteral;
    std::string basic = multi ? "\"\"\"" : "\"";
    for (std::size_t k = literal_in; k < content_end;) {
      std::size_t length = 1;
      const char32_t c = decode_utf8(text, k, length);
      if (text[k] == '\\' || text[k] == '"') basic += '\\', basic += text[k];
      else if (length > 1 && toml_whitespace_test_unsafe(c)) basic += unicode_escape(c);
      else basic.append(text.substr(k, length));
      k += length;
    }
    if (closed) basic += multi ? "\"\"\"" : "\"";
    safe.resize(literal_out);
    safe += basic;
  };
  for (std::size_t i = 0; i < text.size();) {
    const char c = text[i];
    auto starts = [&](std::string_view s) { return text.substr(i, s.size()) == s; };
    auto invalid_escape = [&] {  // what the parser would say, without letting it read on
      return std::optional<Diagnostic>(Diagnostic{SourceLocation{file, line, column},
                                                  "invalid escape sequence: a backslash before a non-ASCII character"});
    };
    if (static_cast<unsigned char>(c) >= 0x80) {
      std::size_t length = 1;
      const char32_t cp = decode_utf8(text, i, length);
      if (state == State::Normal)
        return Diagnostic{SourceLocation{file, line, column},
                          "non-ASCII character outside a string or comment (TOML keys and values are ASCII; put text in "
                          "a \"string\")"};
      const bool unsafe = toml_whitespace_test_unsafe(cp);
      if (!unsafe) safe.append(text.substr(i, length));
      else if (state == State::Comment) safe += '?';
      else if (state == State::Basic || state == State::MultiBasic) safe += unicode_escape(cp);
      else safe.append(text.substr(i, length)), literal_unsafe = true;  // rewritten at the string's end
      after_continuation = false;
      i += length;
      ++column;
      continue;
    }
    std::size_t advance = 1;
    switch (state) {
      case State::Normal:
        if (c == '#') state = State::Comment;
        else if ((c == '"' || c == '\'') && !string_may_start()) last = c;  // not a string to TOML either
        else if (starts("\"\"\"")) state = State::MultiBasic, advance = 3;
        else if (starts("'''")) state = State::MultiLiteral, advance = 3;
        else if (c == '"') state = State::Basic;
        else if (c == '\'') state = State::Literal;
        else if (c != ' ' && c != '\t' && c != '\r') last = c;
        if (state == State::Literal || state == State::MultiLiteral)
          literal_out = safe.size(), literal_in = i + advance, literal_unsafe = false;
        break;
      case State::Comment:
        if (c == '\n') state = State::Normal, last = '\n';
        break;
      case State::Basic:
        if (c == '\\' && i + 1 < text.size() && text[i + 1] != '\n') {
          if (static_cast<unsigned char>(text[i + 1]) >= 0x80) return invalid_escape();
          advance = 2;  // an escape: skip the escaped character
        } else if (c == '"' || c == '\n') {
          state = State::Normal, last = c;
        }
        break;
      case State::Literal:
      case State::MultiLiteral: {
        const bool multi = state == State::MultiLiteral;
        if (multi ? starts("'''") : (c == '\'' || c == '\n')) {
          if (multi) advance = 3;
          if (literal_unsafe) {  // the closing delimiter is written by the rewrite
            rewrite_literal(i, c != '\n');
            if (c == '\n') safe += '\n', ++line, column = 1;
            else column += std::uint32_t(advance);
            state = State::Normal, last = multi ? '\'' : c;
            i += advance;
            continue;
          }
          state = State::Normal, last = multi ? '\'' : c;
        }
        break;
      }
      case State::MultiBasic:
        if (after_continuation && c != ' ' && c != '\t' && c != '\n' && c != '\r') after_continuation = false;
        if (c == '\\') {
          std::size_t j = i + 1;
          while (j < text.size() && (text[j] == ' ' || text[j] == '\t' || text[j] == '\r')) ++j;
          if (j < text.size() && text[j] == '\n') after_continuation = true;
          else if (i + 1 < text.size() && static_cast<unsigned char>(text[i + 1]) >= 0x80) return invalid_escape();
          else if (i + 1 < text.size()) advance = 2;  // an escape: skip the escaped character
        } else if (starts("\"\"\"")) {
          state = State::Normal, last = '"', advance = 3;
        }
        break;
    }
    for (std::size_t k = 0; k < advance && i + k < text.size(); ++k) {
      safe += text[i + k];
      if (text[i + k] == '\n') ++line, column = 1;
      else ++column;
    }
    i += advance;
  }
  if ((state == State::Literal || state == State::MultiLiteral) && literal_unsafe) rewrite_literal(text.size(), false);
  return std::nullopt;
}

class Validator {
 public:
  Validator(std::string file, const PluginRegistry& plugins) : file_(std::move(file)), plugins_(plugins) {}

  ResolvedScene run(std::string_view text, const std::vector<std::string>& overrides) {
    std::string safe_text;
    if (auto refused = parser_safe_text(text, file_, safe_text)) {
      diagnostics_.push_back(*refused);
      throw_all();
    }
    toml::table document;
    try {
      document = toml::parse(std::string_view(safe_text), std::string_view(file_));
    } catch (const toml::parse_error& e) {
      // The parser stops at the first syntax error: there is nothing further to check.
      fail(location(file_, e.source()), "TOML syntax error: " + std::string(e.description()));
      throw_all();
    }
    collect_sections(document);
    apply_overrides(overrides);

    ResolvedScene scene;
    scene.file = file_;
    for (const auto& host : host_sections()) {
      RawSection* raw = find_section(host.name);
      RawSection empty{host.name, SourceLocation{file_, 0, 0}, {}};
      Section section{host.name, nullptr, {}};
      section.config = resolve(raw ? *raw : empty, host.schema, "[" + host.name + "]");
      scene.sections.emplace(host.name, std::move(section));
    }
    for (const auto& role : role_sections()) {
      RawSection* raw = find_section(role.name);
      if (!raw) continue;
      const PluginInfo* plugin = resolve_plugin(*raw, role);
      if (!plugin) continue;
      Section section{role.name, plugin, {}};
      section.config = resolve(*raw, plugin->schema, "[" + role.name + "] (plugin '" + plugin->name + "')");
      scene.sections.emplace(role.name, std::move(section));
    }
    if (!diagnostics_.empty()) throw_all();
    scene.resolved_toml = render(scene);
    return scene;
  }

 private:
  // In file order (the TOML tables iterate by key, not by position), --set problems last.
  [[noreturn]] void throw_all() {
    std::stable_sort(diagnostics_.begin(), diagnostics_.end(), [&](const Diagnostic& a, const Diagnostic& b) {
      auto rank = [&](const Diagnostic& d) { return std::tuple(d.where.file != file_, d.where.line, d.where.column); };
      return rank(a) < rank(b);
    });
    throw SceneError(std::move(diagnostics_));
  }

  void fail(SourceLocation where, std::string message) {
    diagnostics_.push_back(Diagnostic{std::move(where), std::move(message)});
  }

  RawSection* find_section(const std::string& name) {
    for (auto& s : sections_)
      if (s.name == name) return &s;
    return nullptr;
  }

  static std::vector<std::string> section_names() {
    std::vector<std::string> names;
    for (const auto& h : host_sections()) names.push_back(h.name);
    for (const auto& r : role_sections()) names.push_back(r.name);
    return names;
  }

  static bool is_known_section(const std::string& name) {
    const auto names = section_names();
    return std::find(names.begin(), names.end(), name) != names.end();
  }

  std::string unknown_section_message(const std::string& name) const {
    const auto names = section_names();
    std::string message = "unknown section [" + name + "]";
    if (auto near = nearest_match(name, names); !near.empty()) message += "; did you mean [" + near + "]?";
    std::vector<std::string> bracketed;
    for (const auto& n : names) bracketed.push_back("[" + n + "]");
    return message + " valid sections: " + join(bracketed);
  }

  void collect_sections(const toml::table& document) {
    for (auto&& [key, node] : document) {
      const std::string name(key.str());
      const SourceLocation where = location(file_, key.source());
      if (!node.is_table()) {
        if (is_known_section(name))
          fail(where, "[" + name + "] must be a section (a [" + name + "] table), not " + describe(node));
        else
          fail(where, "key '" + name + "' is outside any section; every key belongs to a section such as [scene] or [fluid]");
        continue;
      }
      if (!is_known_section(name)) {
        fail(where, unknown_section_message(name));
        continue;
      }
      RawSection section{name, location(file_, node.source()), {}};
      for (auto&& [k, v] : *node.as_table())
        section.entries.push_back(RawEntry{std::string(k.str()), &v, location(file_, k.source()), location(file_, v.source())});
      sections_.push_back(std::move(section));
    }
  }

  void apply_overrides(const std::vector<std::string>& overrides) {
    const SourceLocation where{"--set", 0, 0};
    for (const auto& text : overrides) {
      const auto eq = text.find('=');
      const std::string path = eq == std::string::npos ? text : text.substr(0, eq);
      const auto dot = path.find('.');
      if (eq == std::string::npos || dot == std::string::npos || dot == 0 || dot + 1 == path.size()) {
        fail(where, "'" + text + "' is not of the form section.key=value (e.g. --set run.episodes=10)");
        continue;
      }
      const std::string section_name = path.substr(0, dot), key = path.substr(dot + 1);
      const std::string value_text = text.substr(eq + 1);
      if (!is_known_section(section_name)) {
        fail(where, unknown_section_message(section_name) + " (in '" + text + "')");
        continue;
      }
      // A TOML value when it parses as one, else the bare text as a string (--set task.plugin=ats).
      auto holder = std::make_unique<toml::table>();
      std::string value_line;
      if (!parser_safe_text("value = " + value_text, "--set", value_line)) {  // refused: the bare text, below
        try {
          *holder = toml::parse(std::string_view(value_line), std::string_view("--set"));
        } catch (const toml::parse_error&) {
          holder = std::make_unique<toml::table>();
        }
      }
      if (!holder->contains("value") || holder->size() != 1) {
        holder = std::make_unique<toml::table>();
        holder->insert("value", value_text);
      }
      const toml::node* node = holder->get("value");
      override_values_.push_back(std::move(holder));
      RawSection* section = find_section(section_name);
      if (!section) {
        sections_.push_back(RawSection{section_name, where, {}});
        section = &sections_.back();
      }
      if (RawEntry* existing = section->find(key)) {
        existing->node = node;
        existing->key_where = existing->value_where = where;
      } else {
        section->entries.push_back(RawEntry{key, node, where, where});
      }
    }
  }

  const PluginInfo* resolve_plugin(RawSection& raw, const RoleSection& role) {
    const std::string kind = to_string(role.kind);
    const auto names = plugins_.names_of_kind(role.kind);
    const std::string available =
        names.empty() ? "no " + kind + " plugins were found on the plugin path (" + path_text() + ")"
                      : kind + " plugins found: " + join(names);
    RawEntry* entry = raw.find("plugin");
    if (!entry) {
      fail(raw.where, "[" + raw.name + "] has no 'plugin' key: write plugin = \"NAME\"; " + available);
      return nullptr;
    }
    if (!entry->node->is_string()) {
      fail(entry->value_where, "[" + raw.name + "] plugin must be a string naming a " + kind + " plugin, not " +
                                   describe(*entry->node) + "; " + available);
      return nullptr;
    }
    const std::string name = entry->node->as_string()->get();
    if (auto reason = invalid_plugin_name(name)) {
      fail(entry->value_where, "[" + raw.name + "] plugin = " + quote(name) + ": " + *reason + "; " + available);
      return nullptr;
    }
    const PluginInfo* plugin = plugins_.find(name);
    if (!plugin) {
      std::string message = "unknown " + kind + " plugin '" + name + "'";
      if (auto near = nearest_match(name, names); !near.empty()) message += "; did you mean '" + near + "'?";
      fail(entry->value_where, message + (message.ends_with("?") ? " " : "; ") + available);
      return nullptr;
    }
    if (plugin->kind() != role.kind) {
      fail(entry->value_where, "plugin '" + name + "' is a " + to_string(plugin->kind()) + " plugin, not a " + kind +
                                   " plugin, so it cannot go in [" + raw.name + "]; " + available);
      return nullptr;
    }
    return plugin;
  }

  std::string path_text() const {
    std::vector<std::string> dirs;
    for (const auto& d : plugins_.path()) dirs.push_back(d.string());
    return dirs.empty() ? "empty" : join(dirs, ":");
  }

  // Converts a written value to the declared type, or explains why it cannot be.
  std::optional<Value> convert(const toml::node& node, const ParamSpec& p, const std::string& what,
                               const SourceLocation& where) {
    auto wrong_type = [&] {
      fail(where, what + " must be " + expected_type(p) + (p.unit.empty() ? "" : " (" + p.unit + ")") +
                      ", not " + describe(node));
      return std::nullopt;
    };
    auto number = [&](const toml::node& n) -> std::optional<double> {
      if (auto* i = n.as_integer()) return static_cast<double>(i->get());
      if (auto* f = n.as_floating_point()) return f->get();
      return std::nullopt;
    };
    switch (p.type) {
      case ParamType::Bool:
        if (auto* b = node.as_boolean()) return Value{b->get()};
        return wrong_type();
      case ParamType::Int:
        if (auto* i = node.as_integer()) return Value{i->get()};
        return wrong_type();
      case ParamType::Real:
        if (auto d = number(node)) return Value{*d};
        return wrong_type();
      case ParamType::String:
        if (auto* s = node.as_string()) return Value{s->get()};
        return wrong_type();
      case ParamType::RealList:
      case ParamType::IntList:
      case ParamType::StringList: {
        const toml::array* array = node.as_array();
        if (!array) return wrong_type();
        std::vector<double> reals;
        std::vector<std::int64_t> ints;
        std::vector<std::string> strings;
        for (const auto& element : *array) {
          if (p.type == ParamType::RealList && number(element)) {
            reals.push_back(*number(element));
          } else if (p.type == ParamType::IntList && element.is_integer()) {
            ints.push_back(element.as_integer()->get());
          } else if (p.type == ParamType::StringList && element.is_string()) {
            strings.push_back(element.as_string()->get());
          } else {
            fail(where, what + " must be " + expected_type(p) + (p.unit.empty() ? "" : " (" + p.unit + ")") +
                            ", but an element is " + describe(element));
            return std::nullopt;
          }
        }
        if (const std::size_t count = reals.size() + ints.size() + strings.size(); p.length && count != p.length) {
          fail(where, what + " must be " + expected_type(p) + (p.unit.empty() ? "" : " (" + p.unit + ")") + ", not " +
                          std::to_string(count) + (count == 1 ? " element" : " elements"));
          return std::nullopt;
        }
        if (p.type == ParamType::RealList) return Value{std::move(reals)};
        if (p.type == ParamType::IntList) return Value{std::move(ints)};
        return Value{std::move(strings)};
      }
    }
    return wrong_type();
  }

  // Range and choices; false (with a diagnostic) when the value is outside them.
  bool check_bounds(const Value& value, const ParamSpec& p, const std::string& what, const SourceLocation& where) {
    auto number_ok = [&](double v, const std::string& shown) {
      if (std::isnan(v)) {
        fail(where, what + " = nan is not a number this key accepts" + (range_text(p).empty() ? "" : ": valid range " + range_text(p)));
        return false;
      }
      if ((p.min && !(v >= *p.min)) || (p.max && !(v <= *p.max))) {
        fail(where, what + " = " + shown + " is out of range: valid range " + range_text(p));
        return false;
      }
      return true;
    };
    auto choice_ok = [&](const std::string& s) {
      if (p.choices.empty() || std::find(p.choices.begin(), p.choices.end(), s) != p.choices.end()) return true;
      std::string message = what + " = " + quote(s) + " is not one of the valid choices: " + join(p.choices);
      if (auto near = nearest_match(s, p.choices); !near.empty()) message += "; did you mean " + quote(near) + "?";
      fail(where, message);
      return false;
    };
    bool ok = true;
    if (auto* i = std::get_if<std::int64_t>(&value)) ok = number_ok(static_cast<double>(*i), std::to_string(*i));
    if (auto* d = std::get_if<double>(&value)) ok = number_ok(*d, format_double(*d));
    if (auto* s = std::get_if<std::string>(&value)) ok = choice_ok(*s);
    if (auto* v = std::get_if<std::vector<double>>(&value))
      for (double x : *v) ok = number_ok(x, format_double(x) + " (an element)") && ok;
    if (auto* v = std::get_if<std::vector<std::int64_t>>(&value))
      for (auto x : *v) ok = number_ok(static_cast<double>(x), std::to_string(x) + " (an element)") && ok;
    if (auto* v = std::get_if<std::vector<std::string>>(&value))
      for (const auto& x : *v) ok = choice_ok(x) && ok;
    return ok;
  }

  Config resolve(RawSection& raw, const Schema& schema, const std::string& label) {
    Config config(raw.name, raw.where);
    std::vector<std::string> valid;
    for (const auto& p : schema.params()) valid.push_back(p.name);
    const bool is_role = !is_host_section(raw.name);
    for (const auto& entry : raw.entries) {
      if (is_role && entry.key == "plugin") continue;
      const ParamSpec* p = schema.find(entry.key);
      if (!p) {
        std::string message = "unknown key '" + entry.key + "' in " + label;
        if (auto near = nearest_match(entry.key, valid); !near.empty()) message += "; did you mean '" + near + "'?";
        fail(entry.key_where, message + (valid.empty() ? " (it takes no keys)" : " valid keys: " + join(valid)));
        continue;
      }
      const std::string what = "[" + raw.name + "] " + entry.key;
      if (entry.node->is_table()) {
        fail(entry.value_where, what + " is a table; scene keys are flat (write " + entry.key + "_x = ..., not nested tables)");
        continue;
      }
      auto value = convert(*entry.node, *p, what, entry.value_where);
      if (!value || !check_bounds(*value, *p, what, entry.value_where)) continue;
      config.set(entry.key, std::move(*value), entry.value_where);
    }
    for (const auto& p : schema.params()) {
      if (config.has(p.name) || raw.find(p.name)) continue;  // written (valid or already reported)
      if (p.required()) {
        fail(raw.where, label + " is missing the required key '" + p.name + "' (" + expected_type(p) +
                            (p.unit.empty() ? "" : ", " + p.unit) + ": " + p.doc + ")");
        continue;
      }
      config.set(p.name, *p.default_value, raw.where);
      defaulted_.insert(raw.name + "." + p.name);
    }
    return config;
  }

  static bool is_host_section(const std::string& name) {
    for (const auto& h : host_sections())
      if (h.name == name) return true;
    return false;
  }

  // Comments must stay on their line, whatever a plugin's doc string holds.
  static std::string one_line(std::string text) {
    for (char& c : text)
      if (c == '\n' || c == '\r') c = ' ';
    return text;
  }

  std::string render(const ResolvedScene& scene) const {
    std::ostringstream out;
    out << "# Resolved scene: every key of every section, defaults filled in.\n"
        << "# Source: " << one_line(file_) << "\n"
        << "# Written by rheo (plugin API " << kApiVersion << "); `rheo run` on this file reproduces the run.\n";
    auto section = [&](const std::string& name, const std::string& doc, const Schema& schema,
                       const PluginInfo* plugin) {
      const Section* s = scene.find(name);
      if (!s) return;
      out << "\n[" << name << "]\n# " << one_line(doc) << "\n";
      if (plugin) out << "plugin = " << quote(plugin->name) << "  # " << one_line(plugin->summary) << "\n";
      for (const auto& p : schema.params()) {
        const auto& entry = s->config.entry(p.name);
        std::string line = p.name + " = " + format_value(entry.value);
        if (line.size() < 40) line.resize(40, ' ');
        std::string comment = "  # ";
        if (!p.unit.empty() && p.unit != "1") comment += "[" + p.unit + "] ";
        comment += one_line(p.doc);
        if (defaulted_.count(name + "." + p.name)) comment += " (default)";
        out << line << comment << "\n";
      }
    };
    for (const auto& h : host_sections()) section(h.name, h.doc, h.schema, nullptr);
    for (const auto& r : role_sections())
      if (const Section* s = scene.find(r.name))
        section(r.name, std::string(to_string(r.kind)) + " plugin", s->plugin->schema, s->plugin);
    return out.str();
  }

  std::string file_;
  const PluginRegistry& plugins_;
  std::vector<RawSection> sections_;
  std::vector<std::unique_ptr<toml::table>> override_values_;
  std::vector<Diagnostic> diagnostics_;
  std::set<std::string> defaulted_;
};

}  // namespace

ResolvedScene load_scene_text(std::string_view text, const std::string& file_label,
                              const std::vector<std::string>& overrides, const PluginRegistry& plugins) {
  return Validator(file_label, plugins).run(text, overrides);
}

ResolvedScene load_scene(const fs::path& file, const std::vector<std::string>& overrides,
                         const PluginRegistry& plugins) {
  std::error_code ec;
  if (!fs::exists(file, ec))
    throw SceneError({Diagnostic{SourceLocation{file.string(), 0, 0}, "scene file does not exist"}});
  if (fs::is_directory(file, ec))
    throw SceneError({Diagnostic{SourceLocation{file.string(), 0, 0}, "is a directory, not a scene file"}});
  std::ifstream in(file, std::ios::binary);
  if (!in) throw SceneError({Diagnostic{SourceLocation{file.string(), 0, 0}, "cannot read the scene file"}});
  std::stringstream text;
  text << in.rdbuf();
  ResolvedScene scene = load_scene_text(text.str(), file.string(), overrides, plugins);
  scene.file = file;
  return scene;
}

}  // namespace rheo::host
