#include "study/sample.hpp"

#include <array>
#include <chrono>
#include <optional>
#include <stdexcept>
#include <string>
#include <tuple>

#include "model/so3.hpp"
#include "perturb/registry.hpp"
#include "sampling/distributions.hpp"
#include "sampling/rng.hpp"
#include "sampling/so3.hpp"
#include "sampling/target.hpp"
#include "study/correlation.hpp"

namespace basin {

namespace {

// The three components of `p` from `source`, in the order 0, 1, 2 (draw(VectorParam)'s).
Vec3 draw_vector(const InputSource& source, const VectorParam& p, Rng& rng, DrawnKey key) {
  const double x = source.value(p.comp[0], rng, key, 0);
  const double y = source.value(p.comp[1], rng, key, 1);
  const double z = source.value(p.comp[2], rng, key, 2);
  return {x, y, z};
}

// Principal moments drawn until physical (positive, triangle inequality; docs/MODEL.md#physics).
Vec3 draw_principal(const InputSource& source, const VectorParam& p, Rng& rng, DrawnKey key,
                    const char* what) {
  for (int attempt = 0; attempt < 100000; ++attempt) {
    const Vec3 v = draw_vector(source, p, rng, key);
    if (physical_principal_moments(v)) return v;
  }
  throw std::runtime_error(std::string("could not draw a physical ") + what +
                           " in 100000 attempts: its distribution almost never satisfies the "
                           "triangle inequality; narrow it");
}

// The drawn inertias of a sample: the plant's moments about its body axes and its products
// (zero unless plant.inertia_products is set), and a given model's principal moments.
struct DrawnMoments {
  Vec3 plant, products, model;
};

// The plant's moments, and products when the study has them, redrawn together until the
// tensor is physical.
std::pair<Vec3, Vec3> draw_plant(const StudyConfig& cfg, const InputSource& source, Rng& r_inertia,
                                 Rng& r_products) {
  if (!cfg.inertia_products)
    return {draw_principal(source, cfg.inertia, r_inertia, DrawnKey::inertia, "plant inertia"),
            Vec3::Zero()};
  for (int attempt = 0; attempt < 100000; ++attempt) {
    const Vec3 p = draw_vector(source, cfg.inertia, r_inertia, DrawnKey::inertia);
    const Vec3 q =
        draw_vector(source, *cfg.inertia_products, r_products, DrawnKey::inertia_products);
    if (physical_plant_inertia(p, q)) return {p, q};
  }
  throw std::runtime_error(
      "could not draw a physical plant inertia tensor in 100000 attempts: its moments and "
      "products almost never make a positive definite tensor whose principal moments satisfy "
      "the triangle inequality; narrow them");
}

// The plant's and (a given model's) the controller's inertias. Each is redrawn on its own
// until physical; when [correlation] names a component of either (or of the products), the two
// and the correlated group are redrawn together instead, so that the accepted draw is the
// copula's conditioned on both being physical (docs/MODEL.md#correlated-dispersions).
DrawnMoments draw_moments(const StudyConfig& cfg, const InputSource& source, std::uint64_t index) {
  Rng r_inertia = make_rng(cfg.seed, index, Stream::inertia);
  Rng r_products = make_rng(cfg.seed, index, Stream::inertia_products);
  Rng r_model = make_rng(cfg.seed, index, Stream::model_inertia);
  const bool given = cfg.model_inertia.kind == ModelInertiaSpec::Kind::given;
  const VectorParam& model = cfg.model_inertia.principal;
  if (!source.ties_moments()) {
    const auto [p, q] = draw_plant(cfg, source, r_inertia, r_products);
    return {p, q,
            given ? draw_principal(source, model, r_model, DrawnKey::model_inertia, "model inertia")
                  : Vec3::Zero()};
  }
  for (int attempt = 0; attempt < 100000; ++attempt) {
    if (attempt > 0) source.next_attempt();
    const Vec3 p = draw_vector(source, cfg.inertia, r_inertia, DrawnKey::inertia);
    std::optional<Vec3> q;
    if (cfg.inertia_products)
      q = draw_vector(source, *cfg.inertia_products, r_products, DrawnKey::inertia_products);
    const Vec3 m = given ? draw_vector(source, model, r_model, DrawnKey::model_inertia) : p;
    if (physical_plant_inertia(p, q) && physical_principal_moments(m))
      return {p, q.value_or(Vec3::Zero()), m};
  }
  throw std::runtime_error(
      "could not draw physical plant and model inertias in 100000 attempts: with their "
      "[correlation] they almost never are physical (the tensor positive definite, the "
      "moments obeying the triangle inequality); narrow them");
}

double max_eigenvalue(const Mat3& S) {
  Eigen::SelfAdjointEigenSolver<Mat3> es(S, Eigen::EigenvaluesOnly);
  return es.eigenvalues().maxCoeff();
}

// The gain K of a sample: K_rel × the largest principal moment of the controller's model, or
// K itself, or the default. `value` turns a Distribution into a number (a draw or its nominal).
template <class Value>
double gain_K(const StudyConfig& cfg, const Mat3& model_inertia, Value&& value) {
  if (cfg.K_rel) return value(*cfg.K_rel) * max_eigenvalue(model_inertia);  // K_rel = K/max
  if (cfg.K) return value(*cfg.K);
  return kDefaultGainK;
}

void store(const Vec3& v, double* out) {
  for (int i = 0; i < 3; ++i) out[i] = v[i];
}

void store(const Mat3& M, double* out) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[3 * r + c] = M(r, c);
}

static_assert(kCaseDrawnKeys.size() == static_cast<std::size_t>(DrawnKey::inertia_products) + 1,
              "model/cases.hpp names every DrawnKey, in its order");

// The drawn keys and the attitude of sample `row` from a case table ([cases] file): a key the
// table has a column for takes its cell, every other is drawn. The draw is made either way, so
// that each stream advances exactly as without the table and the keys the table leaves alone
// take the values they take without it.
class CaseSource final : public InputSource {
 public:
  CaseSource(const CaseTable& t, std::uint64_t row) : table_(t), row_(row) {
    for (std::size_t k = 0; k < kCaseDrawnKeys.size(); ++k) {
      const CaseDrawnKey& d = kCaseDrawnKeys[k];
      for (int c = 0; c < (d.is_vector ? 3 : 1); ++c)
        column_[k][static_cast<std::size_t>(c)] =
            t.column(d.is_vector ? std::string(d.key) + "." + "xyz"[c] : std::string(d.key));
    }
    for (std::size_t i = 0; i < 4; ++i) quaternion_[i] = t.column(kCaseAttitudeColumns[i]);
  }
  double value(const Distribution& d, Rng& rng, DrawnKey key, int component) const override {
    const double drawn = InputSource::value(d, rng, key, component);
    const auto& col = column_[static_cast<std::size_t>(key)][static_cast<std::size_t>(component)];
    return col ? table_.at(row_, *col) : drawn;
  }
  Mat3 attitude(const AttitudeSpec& a, Rng& rng) const override {
    const Mat3 drawn = InputSource::attitude(a, rng);
    if (!quaternion_[0]) return drawn;
    Eigen::Vector4d q;
    for (int i = 0; i < 4; ++i) q[i] = table_.at(row_, *quaternion_[static_cast<std::size_t>(i)]);
    return rotation_from_quaternion(q);
  }

 private:
  const CaseTable& table_;
  std::uint64_t row_;
  std::array<std::array<std::optional<std::size_t>, 3>, kCaseDrawnKeys.size()> column_{};
  std::array<std::optional<std::size_t>, 4> quaternion_{};
};

// `cfg` with the perturbation parameters the case table fixes set to row `row`'s cells, as a
// sweep value is set (model/config.cpp, apply_sweep_value); `cfg` itself when it fixes none.
const StudyConfig& case_perturbations(const StudyConfig& cfg, std::uint64_t row,
                                      StudyConfig& scratch) {
  const CaseTable& t = *cfg.cases;
  bool any = false;
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    for (const PerturbationParam& p : cfg.perturbation_params) {
      const std::string& col = t.columns[c];
      const bool scalar = !p.is_vector && col == p.key;
      const bool component =
          p.is_vector && col.size() == p.key.size() + 2 && col.compare(0, p.key.size(), p.key) == 0;
      if (!scalar && !component) continue;
      if (!any) scratch = cfg;
      any = true;
      const std::size_t i = scalar ? 0 : static_cast<std::size_t>(col.back() - 'x');
      for (PerturbationParam& q : scratch.perturbation_params)
        if (q.key == p.key) q.value.comp[i] = Distribution::literal_of(t.at(row, c));
    }
  }
  return any ? scratch : cfg;
}

// The nominal plant tensor: the moments' and the products' nominal values.
Mat3 nominal_tensor(const StudyConfig& cfg) {
  return inertia_tensor(cfg.inertia.nominal(),
                        cfg.inertia_products ? cfg.inertia_products->nominal() : Vec3::Zero());
}

}  // namespace

StudyConfig case_row_config(const StudyConfig& cfg, std::uint64_t row) {
  if (!cfg.cases) return cfg;
  StudyConfig scratch;
  return case_perturbations(cfg, row, scratch);
}

namespace {

RunInput base_input(const StudyConfig& cfg) {
  RunInput in;
  in.plant.omega0 = cfg.omega0;
  in.plant.eccentricity = cfg.eccentricity;
  in.plant.has_wheels = cfg.gyrostat;
  in.control.law = cfg.law;
  in.control.n = cfg.n;
  in.control.m = cfg.m;
  in.integrator = cfg.integrator;
  in.convergence = cfg.convergence;
  return in;
}

}  // namespace

std::size_t sweep_count(const StudyConfig& cfg) {
  return cfg.sweep ? cfg.sweep->values.size() : 1;
}

StudyConfig sweep_base(const StudyConfig& cfg) {
  StudyConfig base = cfg;  // once per study: the one copy of the values is released at once
  base.sweep.reset();
  base.source_text.clear();
  base.source_text.shrink_to_fit();
  return base;
}

StudyConfig config_for_sweep(const StudyConfig& cfg, std::size_t sweep_index) {
  return config_for_sweep(cfg, cfg.sweep, sweep_index);
}

StudyConfig config_for_sweep(const StudyConfig& base, const std::optional<SweepSpec>& sweep,
                             std::size_t sweep_index) {
  StudyConfig c = base;
  if (sweep) apply_sweep_value(c, base, *sweep, sweep_index);
  return c;
}

RunInput nominal_input(const StudyConfig& cfg) {
  RunInput in = base_input(cfg);
  in.plant.inertia = nominal_tensor(cfg);
  in.plant.wheel_inertia = cfg.gyrostat ? cfg.wheel_inertia.nominal() : Vec3::Zero();
  switch (cfg.model_inertia.kind) {
    case ModelInertiaSpec::Kind::exact:
    case ModelInertiaSpec::Kind::nominal:
      in.control.model_inertia = in.plant.inertia;
      break;
    case ModelInertiaSpec::Kind::given:
      in.control.model_inertia = cfg.model_inertia.principal.nominal().asDiagonal();
      break;
  }
  const double K =
      gain_K(cfg, in.control.model_inertia, [](const Distribution& d) { return d.nominal(); });
  in.control.lambda = K * cfg.omega0 * cfg.omega0;
  in.control.kd = cfg.kd.nominal();
  in.control.kp = cfg.kp ? cfg.kp->nominal() : in.control.lambda;
  const Vec3 H0 = cfg.gyrostat ? cfg.wheel_momentum0.nominal() : Vec3::Zero();
  in.x0 = make_state(Vec3::Zero(), cfg.n, cfg.m, H0, cfg.true_anomaly0);
  in.perturbations = nominal_perturbations(cfg);
  return in;
}

std::vector<DrawnValue> drawn_values(const StudyConfig& cfg) {
  std::vector<DrawnValue> out;
  const auto vector = [&](DrawnKey key, const VectorParam& p) {
    for (int c = 0; c < 3; ++c) out.push_back({key, c, &p.comp[static_cast<std::size_t>(c)]});
  };
  const auto scalar = [&](DrawnKey key, const std::optional<Distribution>& d) {
    if (d) out.push_back({key, 0, &*d});
  };
  vector(DrawnKey::inertia, cfg.inertia);
  if (cfg.inertia_products) vector(DrawnKey::inertia_products, *cfg.inertia_products);
  scalar(DrawnKey::inertia_misalignment_deg, cfg.inertia_misalignment_deg);
  if (cfg.gyrostat) {
    vector(DrawnKey::wheel_inertia, cfg.wheel_inertia);
    vector(DrawnKey::wheel_momentum0, cfg.wheel_momentum0);
  }
  if (cfg.model_inertia.kind == ModelInertiaSpec::Kind::given)
    vector(DrawnKey::model_inertia, cfg.model_inertia.principal);
  if (cfg.K_rel)
    scalar(DrawnKey::K_rel, cfg.K_rel);
  else
    scalar(DrawnKey::K, cfg.K);
  out.push_back({DrawnKey::kd, 0, &cfg.kd});
  scalar(DrawnKey::kp, cfg.kp);
  vector(DrawnKey::omega_rel, cfg.omega_rel);
  return out;
}

double InputSource::value(const Distribution& d, Rng& rng, DrawnKey, int) const {
  return draw(d, rng);
}

Mat3 InputSource::attitude(const AttitudeSpec& a, Rng& rng) const {
  return a.kind == AttitudeSpec::Kind::uniform ? uniform_rotation(rng)
                                               : ball_rotation(rng, a.max_angle);
}

RunInput draw_sample(const StudyConfig& cfg, std::uint64_t index, RunRecord* record) {
  // A study has a case table or a [correlation], never both (io/validate.cpp).
  if (cfg.cases) {
    StudyConfig scratch;
    return draw_sample(case_perturbations(cfg, index, scratch), index,
                       CaseSource(*cfg.cases, index), record);
  }
  if (!cfg.cases_file.empty())
    throw std::logic_error("a study with a case table drawn without it (load_case_table)");
  if (cfg.correlation) return draw_sample(cfg, index, CorrelatedSource(cfg, index), record);
  return draw_sample(cfg, index, InputSource{}, record);
}

RunInput draw_sample(const StudyConfig& cfg, std::uint64_t index, const InputSource& source,
                     RunRecord* record) {
  RunInput in = base_input(cfg);
  const std::uint64_t seed = cfg.seed;

  // Plant inertia: moments and products, then an optional misalignment of the body axes.
  const DrawnMoments moments = draw_moments(cfg, source, index);
  const Vec3& model_principal = moments.model;
  Mat3 theta = inertia_tensor(moments.plant, moments.products);
  if (cfg.inertia_misalignment_deg) {
    Rng r = make_rng(seed, index, Stream::misalignment);
    const double angle =
        source.value(*cfg.inertia_misalignment_deg, r, DrawnKey::inertia_misalignment_deg, 0) *
        kPi / 180.0;
    const Mat3 Rm = axis_angle(uniform_unit_vector(r), angle);
    theta = Rm * theta * Rm.transpose();
    theta = 0.5 * (theta + theta.transpose()).eval();  // exactly symmetric
  }
  in.plant.inertia = theta;

  // The target: fixed, or drawn from its own stream (the principal sampler reads the true Θ).
  if (sampled_target(cfg)) {
    std::tie(in.control.n, in.control.m) = draw_target(cfg.target, seed, index, theta);
  }
  const Vec3 n = in.control.n, m = in.control.m;

  Vec3 H0 = Vec3::Zero();
  if (cfg.gyrostat) {
    Rng r_wi = make_rng(seed, index, Stream::wheel_inertia);
    in.plant.wheel_inertia = draw_vector(source, cfg.wheel_inertia, r_wi, DrawnKey::wheel_inertia);
    Rng r_wm = make_rng(seed, index, Stream::wheel_momentum);
    H0 = draw_vector(source, cfg.wheel_momentum0, r_wm, DrawnKey::wheel_momentum0);
  }

  // The controller's model Θ̂ of the inertia.
  switch (cfg.model_inertia.kind) {
    case ModelInertiaSpec::Kind::exact:
      in.control.model_inertia = theta;
      break;
    case ModelInertiaSpec::Kind::nominal:
      in.control.model_inertia = nominal_tensor(cfg);
      break;
    case ModelInertiaSpec::Kind::given:
      in.control.model_inertia = model_principal.asDiagonal();
      break;
  }
  Rng r_K = make_rng(seed, index, Stream::gain_K);
  const double K = gain_K(cfg, in.control.model_inertia, [&](const Distribution& d) {
    return source.value(d, r_K, cfg.K_rel ? DrawnKey::K_rel : DrawnKey::K, 0);
  });
  in.control.lambda = K * cfg.omega0 * cfg.omega0;  // λ = K ω0²
  Rng r_kd = make_rng(seed, index, Stream::gain_kd);
  in.control.kd = source.value(cfg.kd, r_kd, DrawnKey::kd, 0);
  if (cfg.kp) {
    Rng r_kp = make_rng(seed, index, Stream::gain_kp);
    in.control.kp = source.value(*cfg.kp, r_kp, DrawnKey::kp, 0);
  } else {
    in.control.kp = in.control.lambda;  // the default: the seed's stiffness scale
  }

  // Initial attitude: α0 = R n, β0 = R m, so that R = I is the target and the rotation angle
  // of R is the geodesic distance from it.
  Rng r_att = make_rng(seed, index, Stream::attitude);
  const Mat3 R = source.attitude(cfg.attitude, r_att);
  const Vec3 alpha0 = R * n;
  const Vec3 beta0 = R * m;
  Rng r_w = make_rng(seed, index, Stream::omega_rel);
  const Vec3 omega0 = draw_vector(source, cfg.omega_rel, r_w, DrawnKey::omega_rel);
  in.x0 = make_state(omega0, alpha0, beta0, H0, cfg.true_anomaly0);

  // Perturbations draw from streams of their own (perturb/registry.cpp).
  RunRecord scratch;
  in.perturbations = make_perturbations(cfg, index, (record ? record : &scratch)->perturbation);

  if (record) {
    record->index = index;
    store(alpha0, record->alpha0);
    store(beta0, record->beta0);
    store(omega0, record->omega_rel0);
    store(theta, record->inertia);
    store(in.control.model_inertia, record->model_inertia);
    record->K = K;
    record->kd = in.control.kd;
    record->kp = cfg.law == Law::quaternion_pd ? in.control.kp : 0.0;
    store(in.plant.wheel_inertia, record->wheel_inertia);
    store(H0, record->wheel_momentum0);
    if (sampled_target(cfg)) {
      store(n, record->n);
      store(m, record->m);
    }
  }
  return in;
}

std::pair<Vec3, Vec3> run_target(const RunRecord& rec, const StudyConfig& cfg) {
  if (!sampled_target(cfg)) return {cfg.n, cfg.m};
  return {Vec3(rec.n[0], rec.n[1], rec.n[2]), Vec3(rec.m[0], rec.m[1], rec.m[2])};
}

RunRecord run_sample(const StudyConfig& cfg, std::size_t sweep_index, std::uint64_t index,
                     const StepObserver& observer, const std::atomic<bool>* stop,
                     bool* interrupted) {
  RunRecord rec;
  rec.sweep_index = static_cast<std::int32_t>(sweep_index);
  const auto start = std::chrono::steady_clock::now();
  RunInput in = draw_sample(cfg, index, &rec);
  in.stop = stop;
  const RunResult r = integrate_run(in, observer);
  if (interrupted) *interrupted = r.interrupted;
  rec.out = r;  // the outputs part of the result
  rec.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return rec;
}

}  // namespace basin
