// Anytime-valid confidence sequences (stats/sequential.hpp) against the peeking problem:
// studies monitored after every block of runs, with no real difference, must raise a false
// alarm at most at the nominal rate, where the fixed-sample Wilson interval checked the same
// way does not; with a real difference a sequential check stops early.
//
// False-alarm bounds: with 2000 simulated studies, a true rate of α = 0.05 would exceed the
// threshold used below (125 alarms) with probability 0.007 (binomial), so the check fails for a
// valid sequence with probability below 0.007; the measured rates are far below α. Seeds fixed.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <random>

#include "stats/sequential.hpp"
#include "stats/stats.hpp"

using namespace basin::stats;

namespace {

constexpr int kStudies = 2000, kBlock = 50, kBlocks = 100;  // up to 5000 runs, 100 looks
constexpr double kAlpha = 0.05;

}  // namespace

TEST_CASE("confidence sequence: covers p at every look, the peeked Wilson interval does not",
          "[statistical][sequential]") {
  for (const double p : {0.5, 0.9, 0.99}) {
    std::mt19937_64 gen(42);
    std::bernoulli_distribution run(p);
    int cs_alarms = 0, wilson_alarms = 0;
    for (int st = 0; st < kStudies; ++st) {
      std::uint64_t k = 0, n = 0;
      bool cs_out = false, w_out = false;
      for (int b = 0; b < kBlocks; ++b) {
        for (int i = 0; i < kBlock; ++i) k += run(gen) ? 1 : 0;
        n += kBlock;
        const Interval c = bernoulli_confidence_sequence(k, n, kAlpha);
        const Interval w = wilson(k, n, 1.0 - kAlpha);
        cs_out = cs_out || p < c.low || p > c.high;
        w_out = w_out || p < w.low || p > w.high;
      }
      cs_alarms += cs_out ? 1 : 0;
      wilson_alarms += w_out ? 1 : 0;
    }
    INFO("p = " << p << ": the sequence excluded p at some look in " << cs_alarms << " of "
                << kStudies << " studies, the peeked Wilson interval in " << wilson_alarms);
    CHECK(cs_alarms <= 125);
    CHECK(wilson_alarms > 2 * cs_alarms);  // peeking inflates the fixed-sample interval's errors
    CHECK(wilson_alarms > 125);
  }
}

TEST_CASE(
    "confidence sequence of a difference: no false alarm beyond alpha when A and B are "
    "the same",
    "[statistical][sequential]") {
  std::mt19937_64 gen(7);
  std::bernoulli_distribution run(0.8);
  int alarms = 0;
  for (int st = 0; st < kStudies; ++st) {
    std::uint64_t ka = 0, kb = 0, n = 0;
    bool out = false;
    for (int b = 0; b < kBlocks; ++b) {
      for (int i = 0; i < kBlock; ++i) {
        ka += run(gen) ? 1 : 0;
        kb += run(gen) ? 1 : 0;
      }
      n += kBlock;
      const Interval d = difference_confidence_sequence(ka, n, kb, n, kAlpha);
      out = out || d.low > 0.0 || d.high < 0.0;
    }
    alarms += out ? 1 : 0;
  }
  INFO(alarms << " false alarms in " << kStudies << " studies");
  CHECK(alarms <= 125);
}

TEST_CASE("a sequential requirement check stops early when the design is clearly good",
          "[statistical][sequential]") {
  // Requirement P(converged) >= 0.95 at 95 % when the true P is 0.99: decided (the sequence's
  // lower end above 0.95) long before the fixed-sample worst case; never decided wrongly.
  std::mt19937_64 gen(11);
  std::bernoulli_distribution run(0.99);
  double runs_used = 0.0;
  int wrong = 0;
  for (int st = 0; st < kStudies; ++st) {
    std::uint64_t k = 0, n = 0;
    for (int b = 0; b < kBlocks; ++b) {
      for (int i = 0; i < kBlock; ++i) k += run(gen) ? 1 : 0;
      n += kBlock;
      const Interval c = bernoulli_confidence_sequence(k, n, kAlpha);
      if (c.low >= 0.95) break;
      if (c.high < 0.95) {
        ++wrong;
        break;
      }
    }
    runs_used += static_cast<double>(n);
  }
  const double mean = runs_used / kStudies;
  INFO("mean runs to decide " << mean << " of at most " << kBlock * kBlocks << "; wrong " << wrong);
  CHECK(wrong <= 125);
  CHECK(mean < 0.25 * kBlock * kBlocks);
}

TEST_CASE("confidence sequence: basic properties", "[sequential]") {
  const Interval all = bernoulli_confidence_sequence(0, 0, 0.05);
  CHECK(all.low == 0.0);
  CHECK(all.high == 1.0);
  // It contains the MLE, and is wider than the fixed-sample Wilson interval of the same level.
  const Interval c = bernoulli_confidence_sequence(90, 100, 0.05);
  const Interval w = wilson(90, 100, 0.95);
  CHECK(c.low < 0.9);
  CHECK(c.high > 0.9);
  CHECK(c.low < w.low);
  CHECK(c.high > w.high);
  // At its ends the evidence is ln(1/α).
  CHECK(bernoulli_log_evidence(90, 100, c.low) == Approx(std::log(20.0)).epsilon(1e-9));
  CHECK(bernoulli_log_evidence(90, 100, c.high) == Approx(std::log(20.0)).epsilon(1e-9));
  // All successes: the upper end is 1.
  CHECK(bernoulli_confidence_sequence(50, 50, 0.05).high == 1.0);
}
