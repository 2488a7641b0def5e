// Correlated dispersions ([correlation]; docs/MODEL.md#correlated-dispersions). The components
// a study's [correlation] names are drawn together through a Gaussian copula: with g ~ N(0, I)
// the group's own independent normals, z = L g, L the lower Cholesky factor of the declared
// matrix C (so that z ~ N(0, C) exactly), and each component x_k = F_k⁻¹(Φ(z_k)), F_k its
// declared marginal (from_standard_normal, study/normal_image.hpp), which x_k keeps exactly.
// Every other key is drawn from its own stream as without a correlation.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <vector>

#include "model/config.hpp"
#include "sampling/rng.hpp"
#include "study/sample.hpp"

namespace basin {

// The group of a study: its components in the order of [correlation] keys, and L.
struct CorrelationGroup {
  std::vector<DrawnComponent> members;
  Eigen::MatrixXd L;
  // The position of (key, component) in `members`, or -1.
  int member(DrawnKey key, int component) const;
};

// The group of `cfg`, whose [correlation] is set and valid (validate(), io/validate.hpp).
CorrelationGroup correlation_group(const StudyConfig& cfg);

// Whether [correlation] names a component of plant.inertia, plant.inertia_products or
// control.model_inertia: then a sample redraws the inertias and the group together until
// physical (CorrelatedSource::ties_moments), and P_u(physical) of the image draws the whole
// point.
bool correlates_inertia(const StudyConfig& cfg);

// A sample's draws with its group tied (draw_sample of a study with [correlation]). The g's of
// an attempt are the next normals of the sample's own stream Stream::correlation, so that every
// draw stays a pure function of (seed, sample, key): the first attempt's at construction, the
// next at each next_attempt().
class CorrelatedSource : public InputSource {
 public:
  CorrelatedSource(const StudyConfig& cfg, std::uint64_t index);
  double value(const Distribution& d, Rng& rng, DrawnKey key, int component) const override;
  bool ties_moments() const override { return ties_moments_; }
  void next_attempt() const override;

 private:
  CorrelationGroup group_;
  bool ties_moments_ = false;
  mutable Rng rng_;
  mutable Eigen::VectorXd z_;
};

}  // namespace basin
