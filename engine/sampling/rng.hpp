// Per-sample random streams (docs/MODEL.md#reproducibility). A sample's draws must depend only
// on (seed, sample index, which quantity is being drawn): never on the thread that runs it, the
// order in which samples complete, the total number of samples or an interruption. A
// counter-based generator gives exactly that, because its output is a pure function of a key
// and a counter; there is no shared state to advance and no state to save for a resume.
//
// Generator: Philox4x64-10 of Salmon, Moraes, Dror & Shaw, "Parallel random numbers: as easy
// as 1, 2, 3" (SC11, 2011), the `philox4x64_R(10, ...)` of their Random123 library, whose
// known-answer vectors tests/sampling/test_sampling.cpp checks. Philox is a keyed bijection of
// a 256-bit counter; for a fixed key, distinct counters give distinct 256-bit output blocks,
// and different keys give (to the extent it is a good pseudo-random permutation family, which
// BigCrush supports) independent streams. We use
//
//     key     = (seed, stream)
//     counter = (block, index, substream, 0),   block = 0, 1, 2, ...
//
// so every (seed, index, stream, substream) owns its own 2^64 blocks of 4 words, and the
// mapping from (seed, index, stream, substream, position) to the output is injective by
// construction. The substream is 0 for a sample's draws; the sensor noise uses the control
// step k as its substream, so the noise of step k is a pure function of (seed, sample, k). No
// hashing of the inputs into a shorter seed is involved, so no two samples can collide.
//
// Thread safety: an Rng is a small value (no heap, 88 bytes); make one per sample and per
// stream on the stack. It is not meant to be shared between threads.
#pragma once

#include <cmath>
#include <cstdint>
#include <iterator>

#include "model/random_bits.hpp"

namespace basin {

class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t index, std::uint64_t stream, std::uint64_t substream = 0)
      : key0_(seed), key1_(stream), index_(index), sub_(substream) {}

  // The next 64 random bits: the words of block 0, then of block 1, and so on, in order.
  std::uint64_t next_u64() {
    if (pos_ == 4) refill();
    return buf_[pos_++];
  }

  // In [0, 1) and in (0, 1): model/random_bits.hpp.
  double uniform01() { return unit_interval(next_u64()); }
  double uniform_open01() { return open_unit_interval(next_u64()); }

  // Standard normal by the Box–Muller transform. It consumes two uniforms per pair of
  // normals and returns the second of the pair on the next call, so the sequence of normals
  // is a fixed function of the stream. std::normal_distribution is deliberately not used:
  // its algorithm is implementation-defined, so results would differ between libstdc++ and
  // libc++. The transform is exact (not an approximation); reproducibility across machines
  // then rests only on std::log/std::sqrt/std::sin/std::cos, which are identical on one libm.
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u_open = uniform_open01();
    const auto [z0, z1] = box_muller(u_open, uniform01());
    spare_ = z1;
    has_spare_ = true;
    return z0;
  }

  // Uniform integer in [0, n), n >= 1, without modulo bias (rejection of the top partial
  // block of 2^64 mod n values; the expected number of words is below 2).
  std::uint64_t uniform_index(std::uint64_t n) {
    // 2^64 mod n, computed in 64-bit arithmetic as (2^64 − n) mod n.
    const std::uint64_t reject_below = (0 - n) % n;
    for (;;) {
      const std::uint64_t r = next_u64();
      if (r >= reject_below) return r % n;
    }
  }

  // The raw Philox4x64-10 bijection, exposed for the known-answer test.
  static void philox4x64_10(const std::uint64_t ctr_in[4], const std::uint64_t key_in[2],
                            std::uint64_t out[4]) {
    std::uint64_t c0 = ctr_in[0], c1 = ctr_in[1], c2 = ctr_in[2], c3 = ctr_in[3];
    std::uint64_t k0 = key_in[0], k1 = key_in[1];
    for (int round = 0; round < 10; ++round) {
      if (round > 0) {
        // The Weyl key schedule: golden ratio and sqrt(3) − 1, as in Random123.
        k0 += 0x9E3779B97F4A7C15ULL;
        k1 += 0xBB67AE8584CAA73BULL;
      }
      std::uint64_t hi0, lo0, hi1, lo1;
      mulhilo(0xD2E7470EE14C6C93ULL, c0, hi0, lo0);
      mulhilo(0xCA5A826395121157ULL, c2, hi1, lo1);
      c0 = hi1 ^ c1 ^ k0;
      c1 = lo1;
      c2 = hi0 ^ c3 ^ k1;
      c3 = lo0;
    }
    out[0] = c0;
    out[1] = c1;
    out[2] = c2;
    out[3] = c3;
  }

 private:
  static void mulhilo(std::uint64_t a, std::uint64_t b, std::uint64_t& hi, std::uint64_t& lo) {
    __extension__ typedef unsigned __int128 u128;  // GCC/Clang; one 64x64→128 multiply
    const u128 p = static_cast<u128>(a) * b;
    hi = static_cast<std::uint64_t>(p >> 64);
    lo = static_cast<std::uint64_t>(p);
  }

  void refill() {
    const std::uint64_t ctr[4] = {block_, index_, sub_, 0};
    const std::uint64_t key[2] = {key0_, key1_};
    philox4x64_10(ctr, key, buf_);
    ++block_;
    pos_ = 0;
  }

  std::uint64_t key0_, key1_, index_, sub_;
  std::uint64_t block_ = 0;
  std::uint64_t buf_[4] = {0, 0, 0, 0};
  unsigned pos_ = 4;  // 4 = buffer empty
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// Stream identifiers: each drawn quantity of a sample has its own stream, so adding a new
// randomised parameter never changes the draws of the others. Never renumber these: stored
// results are replayed from them. Add new quantities with new numbers, and a row to the table
// below: a static_assert there refuses two streams with one id. Perturbations take ids from 100
// (their PerturbationKind::stream() returns one of these), the rare-event estimators from 200.
enum class Stream : std::uint64_t {
  inertia = 1,
  misalignment = 2,
  model_inertia = 3,
  gain_K = 4,
  gain_kd = 5,
  attitude = 6,
  omega_rel = 7,
  wheel_inertia = 8,
  wheel_momentum = 9,
  gain_kp = 10,
  target = 11,       // control.target = "random" or "principal" (sampling/target.hpp)
  correlation = 12,  // the independent normals of a [correlation] group (study/correlation.hpp)
  inertia_products = 13,  // plant.inertia_products (study/sample.cpp)
  disturbance = 100,      // [disturbance] draws (perturb/disturbance.hpp)
  actuator = 101,         // [actuator] draws
  control_timing = 102,   // [control] period and delay
  sensor = 103,           // [sensor] errors of a run (the bias)
  sensor_noise = 104,     // [sensor] noise of control step k (substream k)
  subset_start = 200,     // subset simulation, level 0 (study/rare_events.cpp)
  subset_chain = 201,     // subset simulation, the chains
  cross_entropy = 202,    // cross-entropy importance sampling, the levels
  cross_entropy_final = 203,
  physical_fraction = 204,  // P(physical moments) of the standard-normal image (normal_image.cpp)
};

inline constexpr Stream kStreams[] = {Stream::inertia,          Stream::misalignment,
                                      Stream::model_inertia,    Stream::gain_K,
                                      Stream::gain_kd,          Stream::attitude,
                                      Stream::omega_rel,        Stream::wheel_inertia,
                                      Stream::wheel_momentum,   Stream::gain_kp,
                                      Stream::target,           Stream::correlation,
                                      Stream::inertia_products, Stream::disturbance,
                                      Stream::actuator,         Stream::control_timing,
                                      Stream::sensor,           Stream::sensor_noise,
                                      Stream::subset_start,     Stream::subset_chain,
                                      Stream::cross_entropy,    Stream::cross_entropy_final,
                                      Stream::physical_fraction};

constexpr bool distinct_streams() {
  for (std::size_t i = 0; i < std::size(kStreams); ++i)
    for (std::size_t j = i + 1; j < std::size(kStreams); ++j)
      if (kStreams[i] == kStreams[j]) return false;
  return true;
}
static_assert(distinct_streams(),
              "two random streams share an id: stored results replay from these ids, so a new "
              "quantity needs a number of its own");

inline Rng make_rng(std::uint64_t seed, std::uint64_t index, Stream s) {
  return Rng(seed, index, static_cast<std::uint64_t>(s));
}

}  // namespace basin
