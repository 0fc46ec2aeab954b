// Run-time parameters: one TOML file (plus --set overrides) checked against a single
// schema.  The schema is the only list of keys: the reader, the manual's parameter reference
// (`emden --list-params`) and the HDF5 `Parameters` group all come from it.
#pragma once

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace emden {

// Bad input (parameters, files, options): main() prints "emden: error: <what()>" and exits 2.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

enum class ParamType { Bool, Int, Float, String };

struct ParamSpec {
  std::string key;            // "section.name"
  ParamType type;
  std::string default_value;  // TOML literal, e.g. "1.4", "true", "\"cubic\""
  std::string unit;           // "code length", "-" for dimensionless, "" for none
  std::string doc;            // one sentence for the parameter reference
  std::vector<std::string> choices = {};  // allowed values of a string key (empty: any)
  double min = -1e300;        // inclusive numeric bounds
  double max = 1e300;
};

const std::vector<ParamSpec>& param_schema();
const ParamSpec* find_param_spec(const std::string& key);

using ParamValue = std::variant<bool, std::int64_t, double, std::string>;

class Params {
 public:
  // Defaults only (used by tests and generators that run without a file).
  Params();

  // Reads FILE, applies each "key=value" override in order, validates everything.
  // Throws InputError naming file, line and key.
  static Params load(const std::string& file, const std::vector<std::string>& overrides = {});

  // The parameters a restart file holds (key -> TOML literal, as read_restart_parameters
  // gives them; keys this build does not know are left out), then `overrides`.  Messages
  // name `file` as the origin.
  static Params from_literals(const std::string& file, const std::vector<std::pair<std::string, std::string>>& literals,
                              const std::vector<std::string>& overrides = {});
  // Apply one "section.key=value" override (value in TOML syntax, else a string).
  void set_override(const std::string& assignment);
  // The same with the origin `where` for messages (a restart file's parameters).
  void set_literal(const std::string& key, const std::string& literal, const std::string& where);
  // Programmatic setters (tests); checked like overrides.
  void set(const std::string& key, const ParamValue& value);

  double get_double(const std::string& key) const;
  std::int64_t get_int(const std::string& key) const;
  bool get_bool(const std::string& key) const;
  const std::string& get_string(const std::string& key) const;

  // Where a key was set: "file:line", "--set", or "default".
  std::string origin(const std::string& key) const;
  // Throw an InputError about KEY that names where it was set.
  [[noreturn]] void fail(const std::string& key, const std::string& message) const;

  // Every key with its resolved value rendered as TOML text, in schema order.
  std::vector<std::pair<std::string, std::string>> resolved() const;
  const ParamValue& value(const std::string& key) const;

  const std::string& file() const { return file_; }

 private:
  void assign(const std::string& key, ParamValue v, const std::string& where);
  std::map<std::string, ParamValue> values_;
  std::map<std::string, std::string> origin_;
  std::string file_;
};

std::string render_value(const ParamValue& v);

// The value of a TOML literal (the inverse of render_value): a boolean, integer, float or
// string; any other text (an array, a date, not TOML) verbatim as a string.
ParamValue parse_value(const std::string& literal);

}  // namespace emden
