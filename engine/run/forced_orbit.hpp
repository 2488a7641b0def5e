// The forced periodic orbit of a periodically forced closed loop (docs/MODEL.md#forced-orbits).
//
// On an eccentric orbit, or with a torque at orbital rate, the loop is forced with the period
// T = 2π/ω0 (ω0 the mean motion: the true anomaly returns after one anomalistic period) and has
// no rest point: the target is held, at best, in a forced libration. That libration is a
// T-periodic solution x*(t) = x*(t + T) of the closed loop, and it is the reference motion runs
// are judged against.
//
// Method. Newton shooting on the one-period map P(z) = Φ(t0 + T, t0)(z) over z = (δθ, ω1), the
// attitude in exponential coordinates about a guess (α = exp([δθ]×) α_g, β = exp([δθ]×) β_g,
// the convention of dynamics/equilibria.hpp) and the relative rate. The residual is
// F(z) = (log(R(t0 + T) R(t0)ᵀ), ω1(t0 + T) − ω1(t0)), R = [α β α×β][n m n×m]ᵀ; its Jacobian
// by forward differences (six integrations per iteration), a backtracking line search on |F|.
// Every period is integrated by odeint's rkf78 at rtol 1e-12 (as the spectral radius of
// run/sampled_stability.hpp). At the solution the monodromy matrix ∂P/∂z, by central
// differences, gives the Floquet multipliers: the orbit is asymptotically stable when all six
// lie inside the unit circle. One more period, observed at 4096 equally spaced times, gives the
// orbit's largest pointing errors.
//
// The loop is the continuous one (ClosedLoop::operator(): the law's torque through the actuator
// limits, the external torques at their time), without sensor noise; a sampled-data controller
// is analysed as the continuous law it holds. A gyrostat's wheel momentum has neutral directions
// (a family of forced motions, not one orbit), so only rigid plants are analysed.
#pragma once

#include <array>
#include <complex>
#include <string>

#include "dynamics/closed_loop.hpp"
#include "run/run.hpp"

namespace basin {

struct ForcedOrbit {
  bool converged = false;
  std::string message;  // why not, when it did not converge
  double t0 = 0.0;      // the time the orbit's state x0 belongs to [s]
  double period = 0.0;  // T [s]
  State x0{};           // the orbit's state at t0
  int iterations = 0;
  double residual = 0.0;  // |F| at the solution (attitude [rad] and rate scaled by 1/ω0)
  // Floquet multipliers (the monodromy's eigenvalues), sorted by modulus, largest first.
  std::array<std::complex<double>, 6> multipliers{};
  double multiplier_max = 0.0;              // the largest modulus
  bool stable = false;                      // every multiplier inside the unit circle
  double err_n_max = 0.0, err_m_max = 0.0;  // largest pointing errors over one period [rad]
};

struct ForcedOrbitOptions {
  int max_iterations = 30;
  // Converged when the attitude residual [rad] and the rate residual times 1/ω0 are below it.
  double tol = 1e-9;
  bool multipliers = true;  // also the Floquet multipliers
  bool errors = true;       // also the largest errors over the orbit
};

// The forced periodic orbit of `loop` through (near) the state `guess` at time t0, with period
// `period` [s]. Pure function of its arguments.
ForcedOrbit find_forced_orbit(const ClosedLoop& loop, const State& guess, double t0, double period,
                              const ForcedOrbitOptions& opt = {});

// The forced orbit of a design (its nominal RunInput: the study's nominal plant, control and
// perturbations), from the target at rest at t = 0 with the orbit's initial true anomaly: the
// orbit that continues the target. Not converged, with the reason, for an unforced loop.
ForcedOrbit design_forced_orbit(const RunInput& nominal);

}  // namespace basin
