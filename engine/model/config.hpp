// A study configuration: what a study file says, with every default filled in. Produced and
// validated once, at the edge (io/config_reader.cpp reads the TOML and checks each value,
// io/validate.cpp checks what involves several values); the inner layers trust it. The
// meaning of each key is documented in README.md ("Study configs") and
// docs/MODEL.md#study-config.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "model/cases.hpp"
#include "model/keywords.hpp"
#include "model/math.hpp"
#include "model/metrics.hpp"

namespace basin {

// The gain K (λ = K ω0²) of a study that gives neither K nor K_rel: 13 satisfies the seed's
// condition (1.19) for the reference plant Θ = diag(4, 5, 6).
inline constexpr double kDefaultGainK = 13.0;

// Principal moments a rigid body can have: positive, and each at most the sum of the other two
// (the triangle inequality). The sampler redraws inertias until this holds.
inline bool physical_principal_moments(const Vec3& p) {
  return p.minCoeff() > 0.0 && p[0] + p[1] >= p[2] && p[1] + p[2] >= p[0] && p[0] + p[2] >= p[1];
}

// The inertia tensor of a body with moments `moments` about its body axes (the diagonal) and
// off-diagonal elements `products`: component x is Θ_yz, y is Θ_xz, z is Θ_xy (the element
// that couples the two axes other than the component's), so Θ_jk = −∫ r_j r_k dm.
inline Mat3 inertia_tensor(const Vec3& moments, const Vec3& products) {
  Mat3 t = moments.asDiagonal();
  t(1, 2) = t(2, 1) = products[0];
  t(0, 2) = t(2, 0) = products[1];
  t(0, 1) = t(1, 0) = products[2];
  return t;
}

// Whether a symmetric Θ is the inertia tensor of a rigid body: its eigenvalues (the principal
// moments) are physical_principal_moments, i.e. Θ is positive definite and ½ tr(Θ) I − Θ, the
// body's second moment of mass, is positive semidefinite. The diagonal of such a tensor obeys
// the triangle inequality in every frame.
bool physical_inertia_tensor(const Mat3& theta);

// Whether a plant's drawn inertia is physical: the tensor of `moments` (its diagonal) and
// `products` when the study has products of inertia, else `moments` as principal moments.
inline bool physical_plant_inertia(const Vec3& moments, const std::optional<Vec3>& products) {
  return products ? physical_inertia_tensor(inertia_tensor(moments, *products))
                  : physical_principal_moments(moments);
}

// A scalar parameter: a literal or a distribution table.
struct Distribution {
  using Kind = DistKind;
  Kind kind = Kind::literal;
  double value = 0.0;                    // literal
  double low = -kInf, high = kInf;       // uniform bounds; normal truncation bounds (redraw)
  double mean = 0.0, sigma = 0.0;        // normal
  double median = 1.0, sigma_log = 0.0;  // lognormal
  std::vector<double> values;            // choice

  static Distribution literal_of(double v) {
    Distribution d;
    d.value = v;
    return d;
  }
  bool is_literal() const { return kind == Kind::literal; }
  // The nominal value: the literal, the uniform midpoint, the normal mean (clamped into its
  // truncation), the lognormal median, or the first choice.
  double nominal() const;
  // The smallest interval [lo, hi] holding every value it can draw.
  std::pair<double, double> support() const;
  // The same distribution multiplied by a positive factor (an inertia-scale sweep).
  Distribution scaled(double factor) const;
  // One line for messages and `basin validate`, e.g. "uniform(0.5, 1.5)". With `exact` the
  // numbers are the shortest decimals that read back to the same doubles, so two parameters
  // are equal exactly when their exact descriptions are (the compatibility check uses that).
  std::string describe(bool exact = false) const;
};

// A 3-vector parameter: one distribution per component (a literal vector is three literals).
struct VectorParam {
  std::array<Distribution, 3> comp{};
  static VectorParam literal_of(const Vec3& v) {
    VectorParam p;
    for (int i = 0; i < 3; ++i)
      p.comp[static_cast<std::size_t>(i)] = Distribution::literal_of(v[i]);
    return p;
  }
  Vec3 nominal() const { return {comp[0].nominal(), comp[1].nominal(), comp[2].nominal()}; }
  bool is_literal() const {
    return comp[0].is_literal() && comp[1].is_literal() && comp[2].is_literal();
  }
  std::string describe(bool exact = false) const;  // "[1, 2, 3]", "<dist> per component"
};

struct AttitudeSpec {
  using Kind = AttitudeKind;
  Kind kind = Kind::uniform;
  double max_angle = 0.0;  // [rad], ball only
};

struct ModelInertiaSpec {
  using Kind = ModelInertiaKind;
  Kind kind = Kind::exact;
  VectorParam principal;  // given: principal moments (literal or distribution) [kg*m^2]
};

struct SweepSpec {
  SweepParameter parameter = SweepParameter::K;
  std::vector<double> values;
  // SweepParameter::perturbation: the swept key, e.g. "actuator.torque_max", or one component
  // of a 3-vector parameter, e.g. "disturbance.torque_body.y".
  std::string perturbation_key;
  // The parameter's key and the component the sweep sets (0 for a scalar).
  std::pair<std::string, std::size_t> perturbation_target() const {
    const std::size_t n = perturbation_key.size();
    if (n > 2 && perturbation_key[n - 2] == '.') {
      const char c = perturbation_key[n - 1];
      if (c == 'x' || c == 'y' || c == 'z')
        return {perturbation_key.substr(0, n - 2), static_cast<std::size_t>(c - 'x')};
    }
    return {perturbation_key, 0};
  }
  const char* parameter_name() const {
    return parameter == SweepParameter::perturbation ? perturbation_key.c_str()
                                                     : name_of(parameter);
  }
};

// Optional: what a study requires of its results (`basin check`).
struct RequirementsSpec {
  std::optional<double> p_converged_min;
  double confidence = 0.95;
  std::optional<double> t_settle_quantile;  // e.g. 0.95
  std::optional<double> t_settle_max;       // [s]
  // Bounds on quantiles of any per-run metric ("err_n_rms_window.p99.73 <= 0.05 deg").
  std::vector<MetricBound> metrics;
  bool any() const { return p_converged_min || t_settle_max || !metrics.empty(); }
};

// Optional: the runs whose time series the results file keeps ([output] trajectories;
// docs/RESULTS.md#trajectories). They are chosen from the finished study's records and
// re-simulated, bit-identical, when the file is written.
// A study keeps at most kMaxKeptRuns series of at most kMaxKeptPoints points each (a run with
// more accepted steps keeps every s-th, the last always: memory stays bounded).
inline constexpr std::uint64_t kMaxKeptRuns = 100;
inline constexpr std::uint64_t kMaxKeptPoints = 100'000;
struct TrajectoryKeep {
  // failed: every outcome but converged; outcome: one outcome; worst, best: the `count` runs
  // with the largest or smallest `metric`; rows: the study rows `rows`.
  enum class By : std::uint8_t { failed, outcome, worst, best, rows };
  By by = By::failed;
  std::string select;                    // as written: "worst 20 by err_n_rms_window"
  Outcome outcome = Outcome::converged;  // By::outcome
  std::string metric;                    // By::worst, best: a per-run output of /samples
  std::uint64_t count = 0;               // By::worst, best
  std::vector<std::uint64_t> rows;       // By::rows, ascending and distinct
  std::optional<double> dt;              // [s] the uniform grid; none: the accepted steps
};

// Optional: the claim `basin falsify` searches counterexamples to, and its budget
// (study/falsify.hpp). The command line overrides each.
struct FalsifySpec {
  FalsifyClaim claim = FalsifyClaim::unique_minimum;
  double p = 0.99;              // p_converged: the claimed least P(converged)
  std::uint64_t configs = 200;  // designs sampled
  std::uint64_t runs_per_config = 100;
  std::uint64_t refine = 30;  // Nelder–Mead iterations per refined design
  RefineMethod refine_method = RefineMethod::nelder_mead;
  std::uint64_t refine_designs = 3;   // how many of the worst designs are refined
  std::uint64_t fresh_runs = 1000;    // the unbiased re-estimate of the worst design
  std::optional<std::uint64_t> seed;  // none: the study's seed
};

// One basin map: converged fraction binned over one or two per-sample quantities.
struct BasinMapSpec {
  std::string name;
  MapVariable x = MapVariable::err_n0;
  double x_low = 0.0, x_high = 0.0;
  int x_bins = 10;
  std::optional<MapVariable> y;  // none for a 1-D map
  double y_low = 0.0, y_high = 0.0;
  int y_bins = 10;
};

// A parameter of a perturbation (perturb/): its full dotted key, e.g.
// "disturbance.torque_body", and its value. A scalar parameter uses comp[0] only.
struct PerturbationParam {
  std::string key;
  VectorParam value;
  bool is_vector = true;
};

// Optional: correlated dispersions ([correlation]; docs/MODEL.md#correlated-dispersions). The
// named components are drawn together through a Gaussian copula with this correlation matrix,
// each keeping its declared marginal. io/validate.cpp checks the keys and the matrix.
struct CorrelationSpec {
  std::vector<std::string> keys;            // "plant.inertia.x", "control.K", ...
  std::vector<std::vector<double>> matrix;  // its rows, in the order of `keys`
};

// One drawn scalar: a scalar key (component 0) or one component of a vector key.
struct DrawnComponent {
  DrawnKey key = DrawnKey::inertia;
  int component = 0;
  bool operator==(const DrawnComponent& o) const {
    return key == o.key && component == o.component;
  }
};
// Whether a drawn key is a 3-vector (named with a component, "plant.inertia.x").
bool drawn_key_is_vector(DrawnKey key);
// "plant.inertia.x" → (inertia, 0), "control.K" → (K, 0); nothing for any other name.
std::optional<DrawnComponent> parse_drawn_component(std::string_view name);
std::string drawn_component_name(DrawnComponent c);

struct IntegratorOptions {
  Method method = Method::dopri5;
  double rtol = 1e-9;
  double atol = 1e-12;
  double t_final = 200.0;            // horizon [s]
  std::int64_t max_steps = 2000000;  // budget of attempted steps (accepted + rejected)
  double min_step = 0.0;    // [s]; 0 → 1e-12·max(1, t_final). Below it: integrator_failure
  double max_step = kInf;   // [s]
  double fixed_step = 0.0;  // [s]; rk4 only
  double max_wall_seconds = kInf;  // per-run wall-clock limit → timeout
};

struct ConvergenceOptions {
  double angle_tol = 0.1 * kPi / 180.0;  // [rad]
  double rate_tol = 1e-4;                // [rad/s]
  double dwell = 10.0;                   // [s]
  // The final window over which pointing is measured, and over which the window rule judges a
  // run [s]; 0 → one orbit, 2π/ω0.
  double window = 0.0;
  // How convergence is judged (docs/MODEL.md#outcomes): `auto` uses the window statistics for a
  // stochastic or periodically forced loop and the instantaneous dwell rule otherwise.
  ConvergenceRule rule = ConvergenceRule::auto_;
  // Window rule: the fraction of the window's time during which max(err_n, err_m) must be below
  // angle_tol (the time quantile of the error) [-].
  double pointing_quantile = 0.95;
  // Both rules: the largest change of err_n or err_m over the window (the least-squares trend)
  // or over a dwell at rest (instantaneous rule) that counts as no trend, as a fraction of
  // angle_tol [-].
  double drift_fraction = 0.5;
  // At-rest outcomes: the largest geodesic distance [rad] from the run's final attitude to the
  // rest point (or forced orbit) of its own loop that counts as resting there.
  double equilibrium_margin = kPi / 180.0;
  double rate_bound = 1e3;       // [rad/s]
  double momentum_bound = kInf;  // [N*m*s]
  // Early stopping. With both off a run always goes to the horizon and is classified there.
  bool stop_on_certificate = true;  // stop once V certifies the outcome (Monitor, run/run.cpp)
  bool stop_on_dwell = true;        // stop once at rest for `dwell`
};

struct StudyConfig {
  // [study]
  std::string name = "study";
  std::uint64_t samples = 1000;
  std::uint64_t seed = 1;
  double confidence = 0.95;  // for the summary's intervals

  // [orbit]
  double omega0 = 1.0;         // [rad/s]; the mean motion of an eccentric orbit
  double eccentricity = 0.0;   // e, 0 <= e < 1
  double true_anomaly0 = 0.0;  // ν(0) [rad]

  // [plant]
  bool gyrostat = false;                                           // model = "gyrostat"
  VectorParam inertia = VectorParam::literal_of({4.0, 5.0, 6.0});  // principal moments
  std::optional<Distribution> inertia_misalignment_deg;  // angle of a random principal-axis
                                                         // rotation about a random axis [deg]
  // The tensor's off-diagonal elements [Θ_yz, Θ_xz, Θ_xy] (inertia_tensor); with them
  // `inertia` is the diagonal (moments about the body axes), not the principal moments.
  std::optional<VectorParam> inertia_products;
  VectorParam wheel_inertia = VectorParam::literal_of(Vec3::Zero());
  VectorParam wheel_momentum0 = VectorParam::literal_of(Vec3::Zero());

  // [control]
  Law law = Law::full_state;
  Vec3 n = Vec3::UnitZ();
  Vec3 m = Vec3::UnitY();
  TargetKind target = TargetKind::fixed;  // control.target: fixed n, m or a sampler
  std::optional<Distribution> K;          // λ = K ω0²
  std::optional<Distribution> K_rel;      // K = K_rel · max principal moment of the model inertia
  Distribution kd = Distribution::literal_of(1.0);
  std::optional<Distribution> kp;  // quaternion_pd's attitude gain [N*m]; none → λ = K ω0²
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
    o.method = Method::auto_;   // a study's method unless the config sets one (run/steppers.hpp)
    return o;
  }();
  ConvergenceOptions convergence;

  // Perturbations of the seed's ideal loop: every parameter a study sets, in the order of the
  // perturbation registry (perturb/registry.cpp) and of each perturbation's declared keys. A
  // perturbation is active when any of its parameters is set.
  std::vector<PerturbationParam> perturbation_params;
  const PerturbationParam* find_param(const std::string& key) const {
    for (const auto& p : perturbation_params)
      if (p.key == key) return &p;
    return nullptr;
  }

  std::optional<SweepSpec> sweep;
  std::optional<CorrelationSpec> correlation;  // [correlation]
  RequirementsSpec requirements;
  std::vector<BasinMapSpec> basin_maps;
  std::optional<TrajectoryKeep> trajectories;  // [output]
  FalsifySpec falsify;                         // [falsify]: read by `basin falsify` only

  // [cases] file: the case table as written (relative to the study file), "" for none. The
  // table itself is read once, by the reader of a user's study file (or, for a stored config,
  // io/config_reader.hpp's load_case_table), and shared by every copy of the config.
  std::string cases_file;
  std::shared_ptr<const CaseTable> cases;
  // The table's SHA-256 as a results file records it, for a stored config read without its
  // table (`basin compare`, which tells two tables apart by it); "" otherwise.
  std::string cases_recorded_sha256;

  // Where it came from: the full TOML text is stored in every results file.
  std::string source_path;
  std::string source_text;
};

// Sets in `c`, a copy of `base` (a study without its sweep), the swept parameter to the value
// of sweep row `sweep_index`, from base's value (an inertia scale multiplies base's inertia):
// how a sweep row differs from its study. config_for_sweep (study/sample.hpp) is a copy of
// base and this; validate() checks every row with it.
void apply_sweep_value(StudyConfig& c, const StudyConfig& base, const SweepSpec& sweep,
                       std::size_t sweep_index);

// The distribution a sample of `cfg` draws component `c` from, or null when the study does
// not draw it (a wheel key of a rigid plant, the model inertia of an exact or nominal model,
// K of a study that gives K_rel, kp unset, no misalignment).
const Distribution* drawn_distribution(const StudyConfig& cfg, DrawnComponent c);

// True when control.target draws the target per sample (random or principal).
inline bool sampled_target(const StudyConfig& cfg) {
  return cfg.target != TargetKind::fixed;
}

// One problem of a config: the dotted key it concerns and a complete message for the user
// (what is wrong and what to do). The reader turns the key into file:line:column.
struct ConfigIssue {
  std::string key;
  std::string message;
};

// Thrown for invalid user input. `what()` is a complete message for the user, naming the
// file, line and column and the key.
struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace basin
