// [correlation] (docs/MODEL.md#correlated-dispersions) is checked before any work: each
// refusal names the key (file:line) and says which condition failed; the resolved config
// writes the section back exactly.
#include <catch2/catch.hpp>
#include <string>

#include "io/config_reader.hpp"
#include "io/config_writer.hpp"

using namespace basin;

namespace {

const std::string kBase = R"(
[plant]
inertia = [{ dist = "uniform", low = 4.0, high = 6.0 }, 5.0, 6.0]
[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = { dist = "uniform", low = 10.0, high = 20.0 }
kd = { dist = "lognormal", median = 1.0, sigma_log = 0.3 }
)";

StudyConfig parse(const std::string& correlation, const std::string& extra = "") {
  return parse_study_config(kBase + extra + "[correlation]\n" + correlation, "c.toml");
}

// The study is refused with a message that contains every fragment.
void refused(const std::string& correlation, std::initializer_list<const char*> fragments,
             const std::string& extra = "") {
  INFO(correlation);
  try {
    parse(correlation, extra);
    FAIL("accepted");
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    INFO(what);
    for (const char* f : fragments) CHECK(what.find(f) != std::string::npos);
  }
}

const char* kTwo = "matrix = [[1.0, 0.5], [0.5, 1.0]]\n";

}  // namespace

TEST_CASE("[correlation] accepts dispersed keys and a valid matrix", "[config][correlation]") {
  const StudyConfig cfg = parse(
      "keys = [\"plant.inertia.x\", \"control.K\", \"initial.omega_rel.z\"]\n"
      "matrix = [[1.0, 0.5, -0.2], [0.5, 1.0, 0.0], [-0.2, 0.0, 1.0]]\n");
  REQUIRE(cfg.correlation);
  CHECK(cfg.correlation->keys.size() == 3);
  CHECK(cfg.correlation->matrix[0][2] == -0.2);
  const StudyConfig back = parse_study_config(resolved_config_toml(cfg), "resolved.toml");
  REQUIRE(back.correlation);
  CHECK(back.correlation->keys == cfg.correlation->keys);
  CHECK(back.correlation->matrix == cfg.correlation->matrix);
}

TEST_CASE("[correlation] refuses a matrix that is no correlation matrix", "[config][correlation]") {
  const std::string keys = "keys = [\"plant.inertia.x\", \"control.K\", \"control.kd\"]\n";
  refused(
      keys + "matrix = [[1.0, -0.6, -0.6], [-0.6, 1.0, -0.6], [-0.6, -0.6, 1.0]]\n",
      {"c.toml:", "correlation.matrix", "not positive definite", "smallest eigenvalue is -0.2"});
  refused(keys + "matrix = [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n",
          {"not positive definite", "smallest eigenvalue is"});
  refused(keys + "matrix = [[1.0, 0.5, 0.0], [0.4, 1.0, 0.0], [0.0, 0.0, 1.0]]\n",
          {"correlation.matrix[0][1]", "not symmetric", "[1][0] = 0.4"});
  refused(keys + "matrix = [[1.0, 0.5, 0.0], [0.5, 0.9, 0.0], [0.0, 0.0, 1.0]]\n",
          {"correlation.matrix[1][1]", "diagonal must be 1", "0.9"});
  refused(keys + "matrix = [[1.0, 1.5, 0.0], [1.5, 1.0, 0.0], [0.0, 0.0, 1.0]]\n",
          {"correlation.matrix[0][1]", "lies in [-1, 1]", "1.5"});
  refused(keys + "matrix = [[1.0, 0.5, 0.0], [0.5, 1.0], [0.0, 0.0, 1.0]]\n",
          {"correlation.matrix[1]", "not square", "row 1 has 2 entries"});
  refused(keys + kTwo, {"correlation.matrix", "2x2 but there are 3 keys"});
  refused(keys, {"needs both `keys` and `matrix`"});
  refused("matrix = [[1.0, 0.5], 0.5]\n", {"correlation.matrix[1]", "a row must be an array"});
}

TEST_CASE("[correlation] refuses keys that are not dispersed continuous draws",
          "[config][correlation]") {
  refused(std::string("keys = [\"plant.inertia.y\", \"control.K\"]\n") + kTwo,
          {"correlation.keys[0]", "\"plant.inertia.y\" is the literal 5, not a distribution"});
  refused(std::string("keys = [\"control.K\", \"control.kdd\"]\n") + kTwo,
          {"correlation.keys[1]", "is no key a sample draws", "plant.inertia.x|y|z"});
  refused(std::string("keys = [\"plant.inertia\", \"control.K\"]\n") + kTwo,
          {"correlation.keys[0]", "is no key a sample draws"});
  refused(std::string("keys = [\"control.K\", \"control.K\"]\n") + kTwo,
          {"correlation.keys[1]", "named twice"});
  refused(std::string("keys = [\"control.K\", \"control.model_inertia.x\"]\n") + kTwo,
          {"correlation.keys[1]", "not drawn by this study"});
  refused(std::string("keys = [\"control.K\", \"actuator.torque_max\"]\n") + kTwo,
          {"correlation.keys[1]", "perturbation"});
  refused(std::string("keys = [\"control.K\", \"initial.omega_rel.x\"]\n") + kTwo,
          {"correlation.keys[1]", "choice distribution"},
          "[initial]\nomega_rel = [{ dist = \"choice\", values = [0.0, 0.1] }, 0.0, 0.0]\n");
  refused(std::string("keys = [\"control.kd\", \"initial.omega_rel.x\"]\n") + kTwo,
          {"correlation.keys[0]", "set by [sweep]"},
          "[sweep]\nparameter = \"control.kd\"\nvalues = [1.0, 2.0]\n");
}
