// A trajectory carries the control as the plant got it (study/trajectory.hpp): under sampled-data
// control with a delay and sensor noise (tests/data/studies/hardware.toml) the torque is exactly
// zero before the first switch at t = delay, constant from one switch to the next, and its peaks
// are the record's torque_peak bit for bit (the values the run's statistics took); the measured
// attitude and rate are constant from one sample to the next and differ from the true ones by the
// noise; the last point is the record's final state. The same through the lane kernels (dopri5),
// run.cpp's adaptive loop (cash_karp54) and its fixed-step loop (rk4).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "io/config_reader.hpp"
#include "study/sample.hpp"
#include "study/trajectory.hpp"

using namespace basin;

namespace {

bool same_bits(const Vec3& a, const Vec3& b) {
  return std::memcmp(a.data(), b.data(), 3 * sizeof(double)) == 0;
}

// The index of the last event k·period + offset at or before t (-1 before the first), by the
// control clock's arithmetic (run/control_clock.hpp).
long long last_event(double t, double period, double offset) {
  long long k = static_cast<long long>(std::floor((t - offset) / period));
  while (k >= 0 && static_cast<double>(k) * period + offset > t) --k;
  while (static_cast<double>(k + 1) * period + offset <= t) ++k;
  return k;
}

std::vector<TrajectoryPoint> steps_of(const StudyConfig& cfg, std::uint64_t index, RunRecord& rec) {
  std::vector<TrajectoryPoint> pts;
  rec = run_sample_trajectory(cfg, 0, index, [&](const TrajectoryPoint& p) { pts.push_back(p); });
  return pts;
}

}  // namespace

TEST_CASE("a sampled trajectory carries the held, limited torque and the measured state",
          "[study][trajectory]") {
  StudyConfig cfg = read_study_config(std::string(BASIN_TEST_DATA) + "/studies/hardware.toml");
  const double period = 0.05, delay = 0.01;
  for (const Method method : {Method::dopri5, Method::cash_karp54, Method::rk4}) {
    cfg.integrator.method = method;
    cfg.integrator.fixed_step = 0.01;
    for (const std::uint64_t index : {0u, 7u}) {
      INFO("method " << name_of(method) << ", sample " << index);
      RunRecord rec;
      const std::vector<TrajectoryPoint> pts = steps_of(cfg, index, rec);
      REQUIRE(pts.size() > 10);
      // The continuous law at the noise-free initial state commands a torque (what the
      // trajectory used to show); the actuators get none before the delay has passed.
      const RunInput in = draw_sample(cfg, index);
      const ClosedLoop loop(in.plant, in.control, in.perturbations);
      const State& x0 = pts.front().x;
      CHECK(loop.torque(omega_rel_of(x0), alpha_of(x0), beta_of(x0), wheel_momentum_of(x0)).norm() >
            0.0);
      std::size_t before_delay = 0, switches = 0;
      Vec3 peak = Vec3::Zero();
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const TrajectoryPoint& p = pts[i];
        peak = peak.cwiseMax(p.torque.cwiseAbs());
        if (p.t < delay) {
          ++before_delay;
          CHECK(p.torque == Vec3::Zero());
        }
        if (i == 0) continue;
        const TrajectoryPoint& q = pts[i - 1];
        // Held between switches, bit for bit.
        if (last_event(p.t, period, delay) == last_event(q.t, period, delay))
          CHECK(same_bits(p.torque, q.torque));
        else
          ++switches;
        // Measured between samples, bit for bit.
        if (last_event(p.t, period, 0.0) == last_event(q.t, period, 0.0)) {
          CHECK(same_bits(p.alpha_meas, q.alpha_meas));
          CHECK(same_bits(p.omega_rel_meas, q.omega_rel_meas));
        }
      }
      CHECK(before_delay >= 1);
      CHECK(switches > 100);
      // The values the run's torque statistics took.
      for (int a = 0; a < 3; ++a) CHECK(peak[a] == rec.out.torque_peak[a]);
      // At a sample the measurement is the true state plus the sensors' noise and bias.
      const TrajectoryPoint& s0 = pts.front();
      CHECK(s0.alpha_meas != Vec3(alpha_of(s0.x)));
      CHECK(s0.omega_rel_meas != Vec3(omega_rel_of(s0.x)));
      CHECK((s0.alpha_meas - Vec3(alpha_of(s0.x))).norm() < 1e-3);
      // The observer does not change the run: the last point is the record's final state, and
      // the record is run_sample's.
      const RunRecord plain = run_sample(cfg, 0, index);
      const TrajectoryPoint& last = pts.back();
      CHECK(std::memcmp(&last.x[0], rec.out.omega_rel_final, 3 * sizeof(double)) == 0);
      CHECK(std::memcmp(&last.x[3], rec.out.alpha_final, 3 * sizeof(double)) == 0);
      CHECK(std::memcmp(&last.x[6], rec.out.beta_final, 3 * sizeof(double)) == 0);
      CHECK(std::memcmp(&last.t, &rec.out.t_end, sizeof(double)) == 0);
      CHECK(std::memcmp(plain.out.alpha_final, rec.out.alpha_final, 3 * sizeof(double)) == 0);
      CHECK(plain.out.n_steps == rec.out.n_steps);
      CHECK(plain.out.torque_rms == rec.out.torque_rms);
    }
  }
}

TEST_CASE("a uniform grid holds the sampled torque and measurement of the step before it",
          "[study][trajectory]") {
  const StudyConfig cfg =
      read_study_config(std::string(BASIN_TEST_DATA) + "/studies/hardware.toml");
  RunRecord rec;
  const std::vector<TrajectoryPoint> steps = steps_of(cfg, 3, rec);
  const std::vector<TrajectoryPoint> grid = resample_uniform(cfg, 3, steps, 0.003);
  REQUIRE(grid.size() > 1000);
  std::size_t k = 0;
  for (const TrajectoryPoint& p : grid) {
    while (k + 1 < steps.size() && steps[k + 1].t <= p.t) ++k;
    CHECK(same_bits(p.torque, steps[k].torque));
    CHECK(same_bits(p.beta_meas, steps[k].beta_meas));
    if (p.t < 0.01) CHECK(p.torque == Vec3::Zero());
  }
  CHECK(std::memcmp(grid.back().x.data(), steps.back().x.data(), sizeof(State)) == 0);
}

TEST_CASE("a continuous trajectory's torque is the law's through the limits at its state",
          "[study][trajectory]") {
  StudyConfig cfg = read_study_config(std::string(BASIN_TEST_DATA) + "/studies/hardware.toml");
  // Continuous control: no period, delay or sensors (they need sampled control).
  std::vector<PerturbationParam> kept;
  for (const PerturbationParam& p : cfg.perturbation_params)
    if (p.key.rfind("actuator.", 0) == 0) kept.push_back(p);
  cfg.perturbation_params = kept;
  RunRecord rec;
  const std::vector<TrajectoryPoint> pts = steps_of(cfg, 1, rec);
  const RunInput in = draw_sample(cfg, 1);
  const ClosedLoop loop(in.plant, in.control, in.perturbations);
  Vec3 peak = Vec3::Zero();
  for (const TrajectoryPoint& p : pts) {
    Vec3 M = loop.torque(omega_rel_of(p.x), alpha_of(p.x), beta_of(p.x), wheel_momentum_of(p.x));
    loop.perturbations().limit_torque(p.x, M);
    CHECK((p.torque - M).norm() <= 1e-12 * (1.0 + M.norm()));
    CHECK(same_bits(p.alpha_meas, Vec3(alpha_of(p.x))));
    peak = peak.cwiseMax(p.torque.cwiseAbs());
  }
  CHECK(pts.front().torque.norm() > 0.0);
  for (int a = 0; a < 3; ++a) CHECK(peak[a] == rec.out.torque_peak[a]);
}
