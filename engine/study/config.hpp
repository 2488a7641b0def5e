// A validated study configuration (SPEC §3). Produced by io/config_reader from TOML; the
// inner layers trust it (Ceres style: validate once at the edge).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "dynamics/closed_loop.hpp"
#include "run/run.hpp"

namespace basin {

// A scalar parameter: a literal or a distribution table.
struct Distribution {
  enum class Kind : std::uint8_t { literal, uniform, normal, lognormal, choice };
  Kind kind = Kind::literal;
  double value = 0.0;                  // literal
  double low = -kInf, high = kInf;     // uniform bounds; normal truncation bounds (redraw)
  double mean = 0.0, sigma = 0.0;      // normal
  double median = 1.0, sigma_log = 0.0;  // lognormal
  std::vector<double> values;          // choice

  static Distribution literal_of(double v) {
    Distribution d;
    d.value = v;
    return d;
  }
  bool is_literal() const { return kind == Kind::literal; }
  // The nominal value: the literal, the uniform midpoint, the normal mean, the lognormal
  // median, or the first choice.
  double nominal() const;
};

// A 3-vector parameter: one distribution per component (a literal vector is three literals).
struct VectorParam {
  std::array<Distribution, 3> comp{};
  static VectorParam literal_of(const Vec3& v) {
    VectorParam p;
    for (int i = 0; i < 3; ++i) p.comp[static_cast<std::size_t>(i)] = Distribution::literal_of(v[i]);
    return p;
  }
  Vec3 nominal() const {
    return {comp[0].nominal(), comp[1].nominal(), comp[2].nominal()};
  }
  bool is_literal() const {
    return comp[0].is_literal() && comp[1].is_literal() && comp[2].is_literal();
  }
};

struct AttitudeSpec {
  enum class Kind : std::uint8_t { uniform, ball };
  Kind kind = Kind::uniform;
  double max_angle = 0.0;  // [rad], ball only
};

struct ModelInertiaSpec {
  enum class Kind : std::uint8_t { exact, nominal, given };
  Kind kind = Kind::exact;
  VectorParam principal;  // given: principal moments (literal or distribution) [kg*m^2]
};

struct SweepSpec {
  std::string parameter;  // "control.K", "control.K_rel", "control.kd", "plant.inertia_scale",
                          // "orbit.omega0", "initial.omega_sigma"
  std::vector<double> values;
};

// Optional: what a study requires of its results (issue 5, `basin check`).
struct RequirementsSpec {
  std::optional<double> p_converged_min;
  double confidence = 0.95;
  std::optional<double> t_settle_quantile;  // e.g. 0.95
  std::optional<double> t_settle_max;       // [s]
};

// One basin map (issue 4): converged fraction binned over one or two per-sample quantities.
struct BasinMapSpec {
  std::string name;
  std::string x;  // "err_n0", "err_m0", "omega0_norm", "K_rel", "angle0"
  double x_low = 0.0, x_high = 0.0;
  int x_bins = 10;
  std::string y;  // empty for a 1-D map
  double y_low = 0.0, y_high = 0.0;
  int y_bins = 10;
};

struct StudyConfig {
  // [study]
  std::string name = "study";
  std::uint64_t samples = 1000;
  std::uint64_t seed = 1;
  double confidence = 0.95;  // for the summary's intervals

  // [orbit]
  double omega0 = 1.0;  // [rad/s]

  // [plant]
  bool gyrostat = false;          // model = "gyrostat"
  VectorParam inertia = VectorParam::literal_of({4.0, 5.0, 6.0});  // principal moments
  std::optional<Distribution> inertia_misalignment_deg;  // angle of a random principal-axis
                                                          // rotation about a random axis [deg]
  VectorParam wheel_inertia = VectorParam::literal_of(Vec3::Zero());
  VectorParam wheel_momentum0 = VectorParam::literal_of(Vec3::Zero());

  // [control]
  Law law = Law::full_state;
  Vec3 n = Vec3::UnitZ();
  Vec3 m = Vec3::UnitY();
  std::optional<Distribution> K;      // λ = K ω0²
  std::optional<Distribution> K_rel;  // K = K_rel · max principal moment of the model inertia
  Distribution kd = Distribution::literal_of(1.0);
  ModelInertiaSpec model_inertia;

  // [initial]
  AttitudeSpec attitude;
  VectorParam omega_rel = [] {
    VectorParam p;
    for (auto& c : p.comp) {
      c.kind = Distribution::Kind::normal;
      c.sigma = 0.1;
    }
    return p;
  }();

  // [integrator], [convergence]
  IntegratorOptions integrator = [] {
    IntegratorOptions o;
    o.max_wall_seconds = 60.0;  // a study's per-run limit unless the config sets another
    return o;
  }();
  ConvergenceOptions convergence;

  std::optional<SweepSpec> sweep;
  RequirementsSpec requirements;
  std::vector<BasinMapSpec> basin_maps;

  // Where it came from: the full TOML text is stored in every results file.
  std::string source_path;
  std::string source_text;
};

// Thrown for invalid user input. `what()` is a complete message for the user, naming the
// file, line and column and the key.
struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace basin
