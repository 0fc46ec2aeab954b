#include "util/params.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <toml++/toml.h>

#include "util/suggest.hpp"

namespace emden {

namespace {

// The schema key a misspelt or misplaced KEY most likely means ("eos.gama" and "time.gamma":
// "eos.gamma"), or "" when none is near.
std::string nearest_param_key(const std::string& key) {
  std::vector<std::string> keys;
  for (const auto& s : param_schema()) keys.push_back(s.key);
  std::string near = nearest_name(key, keys);
  if (!near.empty()) return near;
  // (a right name in the wrong section: the one key of that name, if there is one)
  const std::string name = key.substr(key.find('.') + 1);
  for (const auto& k : keys)
    if (k.substr(k.find('.') + 1) == name) {
      if (!near.empty()) return "";
      near = k;
    }
  return near;
}

// "WHERE: unknown key 'KEY'", with the key it most likely means.
InputError unknown_key(const std::string& where, const std::string& key) {
  const std::string near = nearest_param_key(key);
  return InputError((where.empty() ? "" : where + ": ") + "unknown key '" + key + "'" +
                    (near.empty() ? "" : " (did you mean '" + near + "'?)"));
}

const char* type_name(ParamType t) {
  switch (t) {
    case ParamType::Bool: return "a boolean";
    case ParamType::Int: return "an integer";
    case ParamType::Float: return "a number";
    case ParamType::String: return "a string";
  }
  return "?";
}

// Convert a TOML node to the schema's type; returns false on a type mismatch.
bool convert(const toml::node& node, ParamType type, ParamValue& out) {
  switch (type) {
    case ParamType::Bool:
      if (auto v = node.value_exact<bool>()) { out = *v; return true; }
      return false;
    case ParamType::Int:
      if (auto v = node.value_exact<std::int64_t>()) { out = *v; return true; }
      // A float that is a whole number is one ("particles = 2e4", as TOML users write 1e6).
      if (auto v = node.value_exact<double>()) {
        const double d = *v;
        if (std::isfinite(d) && d == std::floor(d) && std::abs(d) <= 9.007199254740992e15) {
          out = static_cast<std::int64_t>(d);
          return true;
        }
      }
      return false;
    case ParamType::Float:
      // An integer literal is a fine number ("end = 3").
      if (auto v = node.value_exact<double>()) { out = *v; return true; }
      if (auto v = node.value_exact<std::int64_t>()) { out = static_cast<double>(*v); return true; }
      return false;
    case ParamType::String:
      if (auto v = node.value_exact<std::string>()) { out = *v; return true; }
      return false;
  }
  return false;
}

ParamValue parse_default(const ParamSpec& s) {
  auto tbl = toml::parse("v = " + s.default_value);
  ParamValue v;
  if (!convert(*tbl.get("v"), s.type, v))
    throw std::logic_error("bad default in parameter schema for " + s.key);
  return v;
}

}  // namespace

std::string render_value(const ParamValue& v) {
  struct Visitor {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const {
      // The shortest of 15, 16 or 17 digits that reads back as the same double.
      char buf[64];
      for (int digits = 15; digits <= 17; ++digits) {
        std::snprintf(buf, sizeof buf, "%.*g", digits, d);
        if (std::strtod(buf, nullptr) == d) break;
      }
      std::string s(buf);
      if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // keep it a TOML float
      return s;
    }
    std::string operator()(const std::string& s) const {
      std::string out = "\"";
      for (char c : s) {
        if (c == '"' || c == '\\') out += '\\';
        out += c;
      }
      return out + "\"";
    }
  };
  return std::visit(Visitor{}, v);
}

ParamValue parse_value(const std::string& literal) {
  try {
    const auto tbl = toml::parse("v = " + literal);
    const toml::node& node = *tbl.get("v");
    if (auto b = node.value_exact<bool>()) return *b;
    if (auto i = node.value_exact<std::int64_t>()) return *i;
    if (auto d = node.value_exact<double>()) return *d;
    if (auto t = node.value_exact<std::string>()) return *t;
  } catch (const toml::parse_error&) {
  }
  return literal;
}

Params::Params() {
  for (const auto& s : param_schema()) {
    values_[s.key] = parse_default(s);
    origin_[s.key] = "default";
  }
}

void Params::assign(const std::string& key, ParamValue v, const std::string& where) {
  const ParamSpec* s = find_param_spec(key);
  if (!s) throw unknown_key(where, key);
  if (s->type == ParamType::String && !s->choices.empty()) {
    const auto& str = std::get<std::string>(v);
    bool ok = false;
    std::string list;
    for (const auto& c : s->choices) {
      ok = ok || c == str;
      list += (list.empty() ? "" : ", ") + c;
    }
    if (!ok) throw InputError(where + ": key '" + key + "': '" + str + "' is not one of " + list);
  }
  if (s->type == ParamType::Float || s->type == ParamType::Int) {
    double d = s->type == ParamType::Float ? std::get<double>(v)
                                           : static_cast<double>(std::get<std::int64_t>(v));
    if (!std::isfinite(d) || d < s->min || d > s->max) {
      std::ostringstream msg;
      msg << where << ": key '" << key << "': value " << render_value(v) << " is outside ["
          << s->min << ", " << s->max << "]";
      throw InputError(msg.str());
    }
  }
  values_[key] = std::move(v);
  origin_[key] = where;
}

Params Params::load(const std::string& file, const std::vector<std::string>& overrides) {
  Params p;
  p.file_ = file;
  {
    // An ifstream opens a directory without complaint and reads it as an empty file.
    std::error_code ec;
    if (std::filesystem::is_directory(file, ec))
      throw InputError(file + ": is a folder, not a parameter file");
    std::ifstream probe(file);
    if (!probe) throw InputError(file + ": cannot open parameter file");
  }
  toml::table root;
  try {
    root = toml::parse_file(file);
  } catch (const toml::parse_error& e) {
    std::ostringstream msg;
    msg << file << ":" << e.source().begin.line << ": " << e.description();
    throw InputError(msg.str());
  }
  // Walk sections; every leaf must be a schema key "section.name".
  for (auto&& [sect_key, sect_node] : root) {
    const std::string sect(sect_key.str());
    const auto line = sect_node.source().begin.line;
    auto* tbl = sect_node.as_table();
    if (!tbl) {
      throw InputError(file + ":" + std::to_string(line) + ": key '" + sect +
                       "' must be inside a section such as [" +
                       (find_param_spec("ic." + sect) ? "ic" : "time") + "]");
    }
    for (auto&& [k, node] : *tbl) {
      const std::string key = sect + "." + std::string(k.str());
      const std::string where = file + ":" + std::to_string(node.source().begin.line);
      const ParamSpec* s = find_param_spec(key);
      if (!s) throw unknown_key(where, key);
      ParamValue v;
      if (!convert(node, s->type, v))
        throw InputError(where + ": key '" + key + "' must be " + type_name(s->type));
      p.assign(key, std::move(v), where);
    }
  }
  for (const auto& o : overrides) p.set_override(o);
  return p;
}

namespace {
enum class Parsed { Ok, WrongType, NotToml };
// A TOML value literal for key spec s (as in "key = literal").
Parsed parse_literal(const ParamSpec& s, const std::string& text, ParamValue& v) {
  try {
    auto tbl = toml::parse("v = " + text);
    if (auto* node = tbl.get("v")) return convert(*node, s.type, v) ? Parsed::Ok : Parsed::WrongType;
  } catch (const toml::parse_error&) {
  }
  return Parsed::NotToml;
}
}  // namespace

Params Params::from_literals(const std::string& file,
                             const std::vector<std::pair<std::string, std::string>>& literals,
                             const std::vector<std::string>& overrides) {
  Params p;
  p.file_ = file;
  for (const auto& [key, literal] : literals)
    if (find_param_spec(key)) p.set_literal(key, literal, file);
  for (const auto& o : overrides) p.set_override(o);
  return p;
}

void Params::set_literal(const std::string& key, const std::string& literal, const std::string& where) {
  const ParamSpec* s = find_param_spec(key);
  if (!s) throw unknown_key(where, key);
  ParamValue v;
  if (parse_literal(*s, literal, v) != Parsed::Ok)
    throw InputError(where + ": parameter '" + key + "' = " + literal + " is not " + type_name(s->type));
  assign(key, std::move(v), where);
}

void Params::set_override(const std::string& assignment) {
  const auto eq = assignment.find('=');
  const std::string where = "--set " + assignment;
  if (eq == std::string::npos || eq == 0)
    throw InputError(where + ": expected --set section.key=value");
  const std::string key = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  const ParamSpec* s = find_param_spec(key);
  if (!s) throw unknown_key(where, key);
  ParamValue v;
  const Parsed r = parse_literal(*s, text, v);
  // (not valid TOML: the SPEC says it is taken as a string)
  if (r == Parsed::NotToml && s->type == ParamType::String) v = text;
  else if (r != Parsed::Ok) throw InputError(where + ": key '" + key + "' must be " + type_name(s->type));
  assign(key, std::move(v), "--set");
}

void Params::set(const std::string& key, const ParamValue& value) {
  const ParamSpec* s = find_param_spec(key);
  if (!s) throw unknown_key("", key);
  ParamValue v = value;
  if (s->type == ParamType::Float && std::holds_alternative<std::int64_t>(v))
    v = static_cast<double>(std::get<std::int64_t>(v));
  if (v.index() != static_cast<std::size_t>(s->type))
    throw InputError("key '" + key + "' must be " + type_name(s->type));
  assign(key, std::move(v), "set");
}

const ParamValue& Params::value(const std::string& key) const {
  auto it = values_.find(key);
  if (it == values_.end()) throw std::logic_error("parameter not in schema: " + key);
  return it->second;
}

double Params::get_double(const std::string& key) const { return std::get<double>(value(key)); }
std::int64_t Params::get_int(const std::string& key) const { return std::get<std::int64_t>(value(key)); }
bool Params::get_bool(const std::string& key) const { return std::get<bool>(value(key)); }
const std::string& Params::get_string(const std::string& key) const {
  return std::get<std::string>(value(key));
}

std::string Params::origin(const std::string& key) const {
  auto it = origin_.find(key);
  return it == origin_.end() ? "default" : it->second;
}

void Params::fail(const std::string& key, const std::string& message) const {
  std::string where = origin(key);
  if (where == "default") where = file_.empty() ? "parameters" : file_ + " (default value)";
  throw InputError(where + ": key '" + key + "': " + message);
}

std::vector<std::pair<std::string, std::string>> Params::resolved() const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& s : param_schema()) out.emplace_back(s.key, render_value(values_.at(s.key)));
  return out;
}

}  // namespace emden
