// The DOP853 pair of run/dop853.hpp: its orders, measured on problems with known solutions
// (so a mistyped coefficient shows as a lost order), and its controlled use through odeint.
#include <array>
#include <catch2/catch.hpp>
#include <cmath>

#include "run/dop853.hpp"

namespace {

namespace odeint = boost::numeric::odeint;
using X = std::array<double, 3>;

// A nonlinear, non-autonomous test problem with a closed-form solution:
//   y0' = y0²            y0 = 1/(1 − t)
//   y1' = cos(t) y1      y1 = exp(sin t)
//   y2' = −y0 y2         y2 = 1 − t   (y0 y2 = 1)
struct Problem {
  void operator()(const X& y, X& d, double t) const {
    d[0] = y[0] * y[0];
    d[1] = std::cos(t) * y[1];
    d[2] = -y[0] * y[2];
  }
  static X exact(double t) { return {1.0 / (1.0 - t), std::exp(std::sin(t)), 1.0 - t}; }
};

double max_abs_diff(const X& a, const X& b) {
  double m = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

// The global error at t = T after n fixed steps of the 8th-order solution.
double global_error(int n, double T) {
  basin::Dop853<X> stepper;
  X y = Problem::exact(0.0);
  const double h = T / n;
  for (int k = 0; k < n; ++k) stepper.do_step(Problem{}, y, k * h, h);
  return max_abs_diff(y, Problem::exact(T));
}

// The largest component of the per-step error estimate of one step of size h from t = 0.2.
double error_estimate(double h) {
  basin::Dop853<X> stepper;
  const X y0 = Problem::exact(0.2);
  X y1{}, err{};
  X dydt{};
  Problem{}(y0, dydt, 0.2);
  stepper.do_step(Problem{}, y0, dydt, 0.2, y1, h, err);
  double m = 0.0;
  for (double e : err) m = std::max(m, std::abs(e));
  return m;
}

}  // namespace

TEST_CASE("dop853: the global error falls like h^8", "[run][dop853]") {
  // Halving h divides the error by 2^8 = 256 for an order-8 method; an order-7 slip would give
  // 128. At these step counts the errors stay well above rounding (y0 = 5 at T: 1e-15).
  const double T = 0.8;
  const double e1 = global_error(16, T), e2 = global_error(32, T), e3 = global_error(64, T);
  const double p1 = std::log2(e1 / e2), p2 = std::log2(e2 / e3);
  INFO("errors " << e1 << " " << e2 << " " << e3 << ", observed orders " << p1 << " " << p2);
  CHECK(e3 > 5e-15);
  CHECK(p1 > 7.6);
  CHECK(p2 > 7.6);
  CHECK(p2 < 9.5);
}

TEST_CASE("dop853: the combined error estimate is O(h^8)", "[run][dop853]") {
  // Hairer's err5 ‖err5‖ / √(‖err5‖² + 0.01 ‖err3‖²) with err5 = O(h⁶) and err3 = O(h⁴) is
  // O(h⁸): halving the step divides it by about 2^8.
  const double a = error_estimate(0.04), b = error_estimate(0.02), c = error_estimate(0.01);
  const double p1 = std::log2(a / b), p2 = std::log2(b / c);
  INFO("estimates " << a << " " << b << " " << c << ", orders " << p1 << " " << p2);
  CHECK(p1 > 7.0);
  CHECK(p2 > 7.0);
  CHECK(p2 < 9.5);
}

TEST_CASE("dop853: controlled by odeint, it meets the tolerance", "[run][dop853]") {
  for (const double tol : {1e-6, 1e-9, 1e-12}) {
    X y = Problem::exact(0.0);
    const std::size_t steps = odeint::integrate_adaptive(
        odeint::make_controlled(tol, tol, basin::Dop853<X>()), Problem{}, y, 0.0, 0.9, 0.01);
    const double err = max_abs_diff(y, Problem::exact(0.9));
    INFO("tol " << tol << ": " << steps << " steps, error " << err);
    // y0 = 1/(1 − t) grows to 10 at t = 0.9, so the global error may exceed the local
    // tolerance by the growth of the problem; it must still scale with the tolerance.
    CHECK(err < 1e3 * tol);
    CHECK(steps > 0);
  }
}
