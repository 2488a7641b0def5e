// The little JSON the commands write with --json: numbers and strings (arrays, objects and
// booleans are written inline by the callers). One place, so that inspect, equilibria, compare
// and check escape and round the same way (`basin plan --json` formats its numbers itself).
#pragma once

#include <fmt/core.h>

#include <cmath>
#include <string>

namespace basin::json {

// A number: the shortest text that reads back to the same double; NaN and infinities (which
// JSON lacks) become null.
inline std::string number(double v) {
  if (!std::isfinite(v)) return "null";
  return fmt::format("{}", v);
}

// A string literal with JSON escapes.
inline std::string string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20)
          out += fmt::format("\\u{:04x}", static_cast<unsigned>(static_cast<unsigned char>(c)));
        else
          out += c;
    }
  }
  return out + "\"";
}

}  // namespace basin::json
