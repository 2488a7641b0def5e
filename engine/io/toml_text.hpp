// Values as TOML text, the shortest that read back to the same doubles: what the resolved
// config (io/config_writer.hpp) and the config schema (io/config_schema.hpp) write.
#pragma once

#include <fmt/format.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "model/config.hpp"

namespace basin::toml_text {

// A number: the shortest decimal that reads back to the same double ("{}" of fmt), or inf /
// -inf. An integral value prints without a decimal point, which TOML reads as an integer; the
// reader takes integers wherever it takes numbers.
inline std::string num(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{}", v);
}

// A value the reader converts from degrees (`to_rad`): the shortest decimal d with
// to_rad(d) == rad exactly, so that the round trip is bit-exact even where rad * 180/pi does
// not divide back to rad.
inline std::string degrees(double rad, const std::function<double(double)>& to_rad) {
  const double d0 = rad * kDegPerRad;
  double up = d0, down = d0;
  for (int i = 0; i < 64; ++i) {
    if (to_rad(up) == rad) return num(up);
    if (to_rad(down) == rad) return num(down);
    up = std::nextafter(up, kInf);
    down = std::nextafter(down, -kInf);
  }
  return num(d0);
}

inline std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

inline std::string num_list(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v[i]);
  return s + "]";
}

inline std::string dist(const Distribution& d) {
  switch (d.kind) {
    case DistKind::literal:
      return num(d.value);
    case DistKind::uniform:
      return fmt::format("{{ dist = \"uniform\", low = {}, high = {} }}", num(d.low), num(d.high));
    case DistKind::normal:
      return fmt::format("{{ dist = \"normal\", mean = {}, sigma = {}, low = {}, high = {} }}",
                         num(d.mean), num(d.sigma), num(d.low), num(d.high));
    case DistKind::lognormal:
      return fmt::format("{{ dist = \"lognormal\", median = {}, sigma_log = {} }}", num(d.median),
                         num(d.sigma_log));
    case DistKind::choice:
      return fmt::format("{{ dist = \"choice\", values = {} }}", num_list(d.values));
  }
  return num(d.value);
}

inline std::string vec(const VectorParam& p) {
  return fmt::format("[{}, {}, {}]", dist(p.comp[0]), dist(p.comp[1]), dist(p.comp[2]));
}

inline std::string vec3(const Vec3& v) {
  return fmt::format("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]));
}

}  // namespace basin::toml_text
