// The one list of config fields (io/config_fields.hpp) against the reader: every key a study
// file may contain has a row, so `basin compare` cannot silently treat a new key as equal; and
// each row's text tells two values apart.
#include <algorithm>
#include <catch2/catch.hpp>
#include <set>
#include <string>

#include "io/config_fields.hpp"
#include "io/config_reader.hpp"

namespace {

const basin::ConfigField* field_for(const std::string& key) {
  for (const basin::ConfigField& f : basin::config_fields()) {
    if (f.key == key) return &f;
    if (std::find(f.covers.begin(), f.covers.end(), key) != f.covers.end()) return &f;
  }
  return nullptr;
}

}  // namespace

TEST_CASE("config fields: every key the reader accepts has a row", "[config]") {
  const std::vector<std::string> keys = basin::config_reader_keys();
  REQUIRE(keys.size() >= 40);
  for (const std::string& k : keys) {
    INFO("key " << k);
    CHECK(field_for(k) != nullptr);
  }
}

TEST_CASE("config fields: rows are unique and name accepted keys", "[config]") {
  const std::vector<std::string> keys = basin::config_reader_keys();
  const std::set<std::string> accepted(keys.begin(), keys.end());
  std::set<std::string> seen;
  for (const basin::ConfigField& f : basin::config_fields()) {
    INFO("row " << f.key);
    CHECK(seen.insert(f.key).second);
    CHECK(accepted.count(f.key) == 1);
    REQUIRE(f.text);
  }
}

TEST_CASE("config fields: a changed value changes the row's text", "[config]") {
  // One change per section, each of which must be seen by exactly the row of its key.
  const std::string base = "[study]\nname = \"a\"\n[control]\nkd = 1.0\n";
  const basin::StudyConfig a = basin::parse_study_config(base, "a.toml");
  struct Case {
    const char* key;
    const char* text;
  };
  const Case cases[] = {
      {"control.kd", "[study]\nname = \"a\"\n[control]\nkd = 1.0000000000000002\n"},
      {"study.seed", "[study]\nname = \"a\"\nseed = 2\n[control]\nkd = 1.0\n"},
      {"orbit.omega0", "[study]\nname = \"a\"\n[orbit]\nomega0 = 0.5\n[control]\nkd = 1.0\n"},
      {"integrator.t_final",
       "[study]\nname = \"a\"\n[control]\nkd = 1.0\n[integrator]\nt_final = 100.0\n"},
      {"disturbance.torque_body",
       "[study]\nname = \"a\"\n[control]\nkd = 1.0\n[disturbance]\ntorque_body = [1e-3, 0, 0]\n"},
  };
  for (const Case& c : cases) {
    INFO("changed " << c.key);
    const basin::StudyConfig b = basin::parse_study_config(c.text, "b.toml");
    std::vector<std::string> differ;
    for (const basin::ConfigField& f : basin::config_fields()) {
      if (f.text(a) != f.text(b)) differ.push_back(f.key);
    }
    REQUIRE(differ.size() == 1);
    CHECK(differ.front() == c.key);
  }
}
