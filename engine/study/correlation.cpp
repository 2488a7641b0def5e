#include "study/correlation.hpp"

#include <cassert>

#include "study/normal_image.hpp"

namespace basin {

int CorrelationGroup::member(DrawnKey key, int component) const {
  for (std::size_t i = 0; i < members.size(); ++i)
    if (members[i] == DrawnComponent{key, component}) return static_cast<int>(i);
  return -1;
}

CorrelationGroup correlation_group(const StudyConfig& cfg) {
  assert(cfg.correlation);
  const CorrelationSpec& spec = *cfg.correlation;
  const auto n = static_cast<Eigen::Index>(spec.keys.size());
  CorrelationGroup g;
  for (const std::string& k : spec.keys) g.members.push_back(*parse_drawn_component(k));
  Eigen::MatrixXd C(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      C(i, j) = spec.matrix[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
  const Eigen::LLT<Eigen::MatrixXd> llt(C);
  assert(llt.info() == Eigen::Success);  // validate() refuses a matrix without one
  g.L = llt.matrixL();
  return g;
}

namespace {

// A key whose draws the physical-inertia redraw looks at.
bool moment_key(DrawnKey k) {
  return k == DrawnKey::inertia || k == DrawnKey::inertia_products || k == DrawnKey::model_inertia;
}

}  // namespace

bool correlates_inertia(const StudyConfig& cfg) {
  if (!cfg.correlation) return false;
  for (const std::string& k : cfg.correlation->keys) {
    const std::optional<DrawnComponent> c = parse_drawn_component(k);
    if (c && moment_key(c->key)) return true;
  }
  return false;
}

CorrelatedSource::CorrelatedSource(const StudyConfig& cfg, std::uint64_t index)
    : group_(correlation_group(cfg)), rng_(make_rng(cfg.seed, index, Stream::correlation)) {
  for (const DrawnComponent& m : group_.members)
    if (moment_key(m.key)) ties_moments_ = true;
  next_attempt();
}

void CorrelatedSource::next_attempt() const {
  Eigen::VectorXd g(group_.L.rows());
  for (Eigen::Index i = 0; i < g.size(); ++i) g[i] = rng_.normal();
  z_ = group_.L * g;  // z ~ N(0, C): Cov(L g) = L Lᵀ = C
}

double CorrelatedSource::value(const Distribution& d, Rng& rng, DrawnKey key, int component) const {
  const int k = group_.member(key, component);
  if (k < 0) return InputSource::value(d, rng, key, component);
  return from_standard_normal(d, z_[k]);
}

}  // namespace basin
