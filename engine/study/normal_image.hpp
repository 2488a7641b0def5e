// The standard-normal image of a study (docs/STATISTICS.md#the-standard-normal-image): an
// isoprobabilistic transform from a point u of R^d, U ~ N(0, I), to the inputs of one run, such
// that the inputs of T(U) have exactly the study's distribution. The rare-event estimators
// (study/rare_events.hpp) work in u; `basin estimate` maps each of their points to a run here.
//
// The coordinates, in this order (only those of keys the study disperses):
//   each dispersed scalar, and each dispersed component of a 3-vector key, in draw_sample's
//   order (plant.inertia x y z, plant.inertia_products x y z, plant.inertia_misalignment_deg,
//   plant.wheel_inertia x y z,
//   plant.wheel_momentum0 x y z, control.model_inertia x y z, control.K or control.K_rel,
//   control.kd, control.kp): x = F⁻¹(Φ(u_k)) for its declared marginal;
//   initial.attitude, 4 coordinates: "uniform" → the unit quaternion u/|u| of 4 normals
//   (exactly Haar); "ball" → the axis v/|v| of the first 3 (uniform on S²) and the angle
//   θ = G⁻¹(Φ(u_4)), G the ball's angle CDF (exact; none for a ball of radius 0);
//   initial.omega_rel x y z: as a dispersed scalar each.
// With [correlation], the marginals map z = correlated(image, u) instead of u: the group's
// coordinates become L u_c, so that its inputs have the declared copula and T(U) still has
// exactly the study's distribution.
// Every other input (a sampled control.target, the misalignment's axis, the perturbations'
// draws) is the one sample `index` of the study draws: the same for every point, so that a run
// is a function of u alone. The estimate is then conditional on those inputs.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/record.hpp"
#include "run/run.hpp"
#include "study/sample.hpp"

namespace basin {

struct NormalImage {
  // The coordinates' names, e.g. "plant.inertia.x", "initial.attitude.q0" (dimension = size).
  std::vector<std::string> names;
  // The first coordinate of each drawn key's component (-1: not a coordinate, a literal).
  int slot[kDrawnKeys][3];
  int attitude = -1;  // the first of the attitude's 4 coordinates (-1: a ball of radius 0)
  // [correlation]: the coordinates of its components, in the order of its keys, and the lower
  // Cholesky factor L of its matrix (study/correlation.hpp); empty without one.
  std::vector<int> correlated;
  Eigen::MatrixXd L;
  int dimension() const { return static_cast<int>(names.size()); }
};

// The point z whose coordinates the marginals map: u itself, except that the coordinates of a
// [correlation] group are z_c = L u_c, so that the group's inputs have the study's copula
// (exactly as CorrelatedSource draws them from g = u_c).
Eigen::VectorXd correlated(const NormalImage& image, const Eigen::VectorXd& u);

// The image of `cfg`. Throws ConfigError (exit 2) naming the key when an input cannot be
// mapped: a choice distribution (discrete), a dispersed perturbation parameter (its draws live
// in the perturbation's own stream), or a [sweep].
NormalImage normal_image(const StudyConfig& cfg);

// draw_sample redraws principal moments that violate the triangle inequality, so the study's
// moments have the product of the marginals conditioned on the physical set S. In u that is
// N(0, I) conditioned on T(u) ∈ S: P(fail) = P_u(fail and physical) / P_u(physical).
// physical_at_point says whether u maps into S (plant and model inertia); physical_fraction
// is P_u(physical) by `draws` independent draws of the marginals alone (no runs), exactly 1
// when no support box admits an unphysical vector, and its c.o.v. in *cov.
bool physical_at_point(const StudyConfig& cfg, const NormalImage& image, const Eigen::VectorXd& u);
double physical_fraction(const StudyConfig& cfg, std::uint64_t seed, std::uint64_t draws,
                         double* cov);

// x = F⁻¹(Φ(u)) for a continuous distribution d (a literal is its value): uniform, normal
// truncated to [low, high] (inverted on the side of the median that keeps its tail exact),
// lognormal. Throws std::invalid_argument for a choice.
double from_standard_normal(const Distribution& d, double u);

// The inputs of the run at point u (u.size() == image.dimension()), the other inputs those of
// sample `index`; fills `record`'s input fields as draw_sample does.
RunInput input_at_point(const StudyConfig& cfg, const NormalImage& image, const Eigen::VectorXd& u,
                        std::uint64_t index, RunRecord* record = nullptr);

}  // namespace basin
