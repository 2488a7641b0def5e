// The one description of every config key (docs/MODEL.md#study-config), in the spirit of
// Drake's Serialize(Archive*): for each key its section and name, its units, its meaning and
// default as the README's key table states them, its role (part of the study's hypothesis, or
// only of how it is computed), and how it is read (type and range checks, with the message's
// hint), written into the resolved config, compared and shown. Everything that walks the keys
// walks this list: the reader (unknown keys, "it belongs in" hints, each key's own read), the
// resolved-config writer (io/config_writer.hpp), compare's field list (io/config_fields.hpp),
// `basin validate`'s description of a study, falsify's study writer, and the README's key table
// (`basin validate --keys`, which tests/io/config_docs_test.sh compares with README.md). Rules
// that tie several keys together (give K or K_rel, not both) are the reader's section rules
// (io/config_reader.cpp) and validate() (io/validate.hpp).
//
// To add a key: one entry in config_schema.cpp (and its member in model/config.hpp). A key
// without an entry is rejected by the reader as unknown, is missing from the resolved config
// and from compare, and fails the README check; the round-trip test
// (tests/io/test_config_schema.cpp) reads, writes and reads back every entry.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "model/config.hpp"

namespace basin {

enum class FieldRole : unsigned char {
  hypothesis,   // differs → the studies test different hypotheses (compare refuses)
  computation,  // differs → same hypothesis, other numerics or reporting (compare warns)
};

// What a key's reader is given (io/toml_reader.hpp defines it): the reader, the key's TOML
// node and its dotted key.
struct KeyRead;

struct KeyDecl {
  std::string section;       // "convergence"; "" for the array of tables [[basin_map]]
  std::string key;           // "rate_tol"; a perturbation's inline-table key is dotted
  std::string units;         // "rad/s", "deg", ""
  std::string meaning;       // one line for people: the README's key table
  std::string default_text;  // the default as the README states it ("1e-4 †", "one orbit")
  FieldRole role = FieldRole::hypothesis;
  // Reads the key's value with its type and range checks; empty for a key its section's rules
  // read (control.law, which the plant's rules need first).
  std::function<void(const KeyRead&, StudyConfig&)> read;
  // The value as resolved TOML, or nothing (the key is unset: the comment `unset`, if any, is
  // written instead, e.g. "inertia_misalignment_deg: none (principal axes on the body axes)").
  std::function<std::optional<std::string>(const StudyConfig&)> write;
  std::function<std::string(const StudyConfig&)> unset;
  // The value as exact text: two studies have the same value exactly when their texts are
  // equal (compare's field list).
  std::function<std::string(const StudyConfig&)> text;
  // The value for people (`basin validate`), or nothing when the key does not apply to the
  // study (kp of a seed law, the wheels of a rigid plant).
  std::function<std::optional<std::string>(const StudyConfig&)> shown;
  // Keys this one's text covers: another way of writing the same value (orbits → t_final).
  std::vector<std::string> covers;
  bool perturbation = false;  // a perturbation's parameter (read in registry order)

  std::string dotted() const { return section.empty() ? key : section + "." + key; }
};

// Every key, in the order of a study file: the fixed sections', each perturbation's (from its
// PerturbationKind, perturb/registry.hpp), then [[basin_map]].
const std::vector<KeyDecl>& config_schema();

// The top-level tables in the order of a study file (the fixed ones, then the perturbations').
const std::vector<std::string>& config_sections();

// The keys of one section (the head of a dotted inline-table key: `torque_periodic`).
std::vector<std::string> section_keys(std::string_view section);

// The README's key table, one row per key: `basin validate --keys`.
std::string key_table_markdown();

}  // namespace basin
