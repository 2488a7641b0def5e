#include "model/config.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cassert>

namespace basin {

namespace {

// `exact` prints the shortest decimal that reads back to the same double, so that two values
// differ exactly when their texts differ; otherwise 6 significant digits for people.
std::string num(double v, bool exact) {
  return exact ? fmt::format("{}", v) : fmt::format("{:g}", v);
}

}  // namespace

std::pair<double, double> Distribution::support() const {
  switch (kind) {
    case Kind::literal:
      return {value, value};
    case Kind::uniform:
    case Kind::normal:
      return {low, high};
    case Kind::lognormal:
      return sigma_log > 0.0 ? std::pair{0.0, kInf} : std::pair{median, median};
    case Kind::choice: {
      const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
      return {*lo, *hi};
    }
  }
  return {-kInf, kInf};
}

double Distribution::nominal() const {
  switch (kind) {
    case Kind::literal:
      return value;
    case Kind::uniform:
      return 0.5 * (low + high);
    case Kind::normal:
      // The mean may lie outside an asymmetric truncation window; the nominal value must be
      // a value the distribution can produce.
      return std::clamp(mean, low, high);
    case Kind::lognormal:
      return median;
    case Kind::choice:
      assert(!values.empty());
      return values.front();
  }
  assert(false && "unknown distribution kind");
  return value;
}

Distribution Distribution::scaled(double f) const {
  Distribution d = *this;
  d.value *= f;
  d.low *= f;
  d.high *= f;
  d.mean *= f;
  d.sigma *= f;
  d.median *= f;
  for (double& v : d.values) v *= f;
  return d;
}

std::string Distribution::describe(bool exact) const {
  switch (kind) {
    case Kind::literal:
      return num(value, exact);
    case Kind::uniform:
      return fmt::format("uniform({}, {})", num(low, exact), num(high, exact));
    case Kind::normal: {
      std::string s = fmt::format("normal(mean {}, sigma {}", num(mean, exact), num(sigma, exact));
      if (std::isfinite(low) || std::isfinite(high)) {
        s += fmt::format(", truncated to [{}, {}]", num(low, exact), num(high, exact));
      }
      return s + ")";
    }
    case Kind::lognormal:
      return fmt::format("lognormal(median {}, sigma_log {})", num(median, exact),
                         num(sigma_log, exact));
    case Kind::choice: {
      std::string s = "choice{";
      for (std::size_t i = 0; i < values.size(); ++i) {
        s += (i > 0 ? ", " : "") + num(values[i], exact);
      }
      return s + "}";
    }
  }
  return "?";
}

std::string VectorParam::describe(bool exact) const {
  const std::string c0 = comp[0].describe(exact), c1 = comp[1].describe(exact),
                    c2 = comp[2].describe(exact);
  if (!is_literal() && c0 == c1 && c1 == c2) return c0 + " per component";
  return fmt::format("[{}, {}, {}]", c0, c1, c2);
}

}  // namespace basin
