// Helpers for reading a TOML document into typed values with messages that name the file, the
// line and column, the full dotted key, what is wrong and what to do: typed reads (numbers,
// integers, strings, booleans, keywords, 3-vectors), parameters (a literal or a distribution
// table), allowed-key checks with did-you-mean hints, and the position of every key read, so
// that validate()'s issues (io/validate.hpp) can be reported where the user wrote the key.
// Used by io/config_reader.cpp, which holds one parser per section of a study file.
#pragma once

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <functional>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "io/value_checks.hpp"
#include "model/config.hpp"

namespace basin::toml_read {

using namespace checks;
using Keys = std::vector<std::string_view>;

inline const char* type_phrase(toml::node_type t) {
  switch (t) {
    case toml::node_type::none:
      return "nothing";
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a floating-point number";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
  }
  return "an unknown value";
}

inline std::string join(const Keys& words) {
  std::string out;
  for (std::size_t i = 0; i < words.size(); ++i) {
    if (i > 0) out += ", ";
    out += words[i];
  }
  return out;
}

inline std::string quoted_list(const Keys& words) {
  std::string out;
  for (std::size_t i = 0; i < words.size(); ++i) {
    if (i > 0) out += (i + 1 == words.size()) ? " or " : ", ";
    out += fmt::format("\"{}\"", words[i]);
  }
  return out;
}

// Levenshtein distance, for "did you mean" hints on misspelt keys and names.
inline std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      const std::size_t cost = (a[i - 1] == b[j - 1]) ? 0 : 1;
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + cost});
      diag = up;
    }
  }
  return row[b.size()];
}

// " did you mean `x`?" when one of `allowed` is close to `word`, else "".
inline std::string suggestion(std::string_view word, const Keys& allowed) {
  std::string_view best;
  std::size_t best_d = 3;  // at most two edits away
  for (std::string_view a : allowed) {
    const std::size_t d = edit_distance(word, a);
    if (d < best_d) {
      best_d = d;
      best = a;
    }
  }
  return best.empty() ? std::string() : fmt::format(" did you mean `{}`?", best);
}

inline std::string dotted(const std::string& prefix, std::string_view key) {
  return prefix.empty() ? std::string(key) : fmt::format("{}.{}", prefix, key);
}

inline bool earlier(const toml::source_position& a, const toml::source_position& b) {
  return a.line < b.line || (a.line == b.line && a.column < b.column);
}

// The position of a node. Tables that toml++ created implicitly (the `a` of `[a.b]`) may carry
// no position; then the earliest position among their children stands in for it.
inline toml::source_position position_of(const toml::node& n) {
  if (n.source().begin) return n.source().begin;
  toml::source_position best{};
  auto consider = [&](const toml::node& child) {
    const toml::source_position p = position_of(child);
    if (p && (!best || earlier(p, best))) best = p;
  };
  if (const toml::table* t = n.as_table()) {
    for (auto&& [k, v] : *t) {
      if (k.source().begin && (!best || earlier(k.source().begin, best))) best = k.source().begin;
      consider(v);
    }
  } else if (const toml::array* a = n.as_array()) {
    for (const toml::node& v : *a) consider(v);
  }
  return best;
}

// How much of a key and of a message an error shows: longer ones are cut, with an ellipsis and
// the length (the rest is never of use in a message).
inline constexpr std::size_t kMaxKeyShown = 120;
inline constexpr std::size_t kMaxMessageShown = 4000;
inline std::string clipped(std::string_view s, std::size_t max) {
  if (s.size() <= max) return std::string(s);
  std::size_t cut = max;
  while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80) --cut;  // UTF-8
  return fmt::format("{}… ({} bytes)", s.substr(0, cut), s.size());
}

inline std::string fmt_num(double v) {
  return fmt::format("{:g}", v);
}

// Names must be usable as file names and HDF5 group names.
// The longest study or map name: it names the output file (results/<name>.h5 plus the
// .partial, .tmp and .lock suffixes must fit a file name of 255 bytes).
inline constexpr std::size_t kMaxNameLength = 200;

inline bool is_plain_name(const std::string& s) {
  if (s.empty()) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '.' || c == '-';
  });
}

// A [table] of the document (possibly absent) and its dotted prefix, for lookups and messages.
struct Section {
  const toml::table* table = nullptr;
  std::string prefix;

  const toml::node* get(std::string_view k) const { return table ? table->get(k) : nullptr; }
  std::string key(std::string_view k) const { return dotted(prefix, k); }
};

// The words of a keyword enum, from its one table in model/keywords.hpp.
template <class E>
Keys words_of() {
  Keys out;
  for (const auto& k : keywords<E>()) out.emplace_back(k.name);
  return out;
}
class Reader {
 public:
  // `home_hint(word, prefix)` says where a key that is unknown under `prefix` belongs (" it
  // belongs in [x];"), or "".
  using HomeHint = std::function<std::string(std::string_view word, const std::string& prefix)>;
  Reader(std::string path, HomeHint home_hint)
      : path_(std::move(path)), home_hint_(std::move(home_hint)) {}

  // The key and the message are cut to a readable length (a key of a megabyte gives a line,
  // not a megabyte of message).
  [[noreturn]] void fail(toml::source_position pos, std::string_view key,
                         std::string_view what) const {
    if (!pos) pos = toml::source_position{1, 1};
    throw ConfigError(fmt::format("{}:{}:{}: key `{}`: {}", path_, pos.line, pos.column,
                                  clipped(key, kMaxKeyShown), clipped(what, kMaxMessageShown)));
  }
  [[noreturn]] void fail(const toml::node& at, std::string_view key, std::string_view what) const {
    fail(position_of(at), key, what);
  }

  // Remembers where `key` was written, so that validate()'s issues, which name keys, can be
  // reported at their line and column. The first node read under a key wins.
  void note(const toml::node& n, const std::string& key) const {
    positions_.emplace(key, position_of(n));
  }

  // Fails at the position of the issue's key, or of its nearest written parent key (a
  // defaulted key has no position of its own).
  [[noreturn]] void fail(const ConfigIssue& issue) const {
    std::string key = issue.key;
    while (!key.empty()) {
      if (auto it = positions_.find(key); it != positions_.end()) {
        fail(it->second, issue.key, issue.message);
      }
      const auto cut = key.find_last_of(".[");
      key = cut == std::string::npos ? std::string() : key.substr(0, cut);
    }
    fail(toml::source_position{1, 1}, issue.key, issue.message);
  }

  // Rejects the first (in document order) key of `t` that is not in `allowed`.
  void check_keys(const toml::table& t, const std::string& prefix, const Keys& allowed,
                  std::string_view where) const {
    const toml::key* first = nullptr;
    for (auto&& [k, v] : t) {
      if (std::find(allowed.begin(), allowed.end(), k.str()) != allowed.end()) continue;
      if (first == nullptr || earlier(k.source().begin, first->source().begin)) first = &k;
    }
    if (first == nullptr) return;
    std::string hint = suggestion(first->str(), allowed);
    if (hint.empty() && home_hint_) hint = home_hint_(first->str(), prefix);
    if (hint.empty()) hint = " remove it or fix its spelling;";
    fail(first->source().begin, dotted(prefix, first->str()),
         fmt::format("unknown key in {};{} the keys there are: {}", where, hint, join(allowed)));
  }

  Section section(const toml::table& root, std::string_view name, const Keys& allowed) const {
    Section s;
    s.prefix = std::string(name);
    if (const toml::node* n = root.get(name)) {
      s.table = n->as_table();
      if (s.table == nullptr) {
        fail(*n, name,
             fmt::format("expected a table, got {}; write the keys under a [{}] header",
                         type_phrase(n->type()), name));
      }
      check_keys(*s.table, s.prefix, allowed, fmt::format("[{}]", name));
    }
    return s;
  }

  // ---- Typed values. Integers are accepted wherever a number is expected.

  double number(const toml::node& n, const std::string& key, bool allow_inf = false) const {
    note(n, key);
    double v = 0.0;
    if (const auto* i = n.as_integer()) {
      v = static_cast<double>(i->get());
    } else if (const auto* f = n.as_floating_point()) {
      v = f->get();
    } else {
      fail(n, key,
           fmt::format("expected a number, got {}; {}", type_phrase(n.type()),
                       n.is_string() ? "write it without quotes" : "write a number such as 1.0"));
    }
    if (std::isnan(v)) fail(n, key, "expected a number, got nan; give a finite value");
    if (!allow_inf && std::isinf(v)) {
      fail(n, key, fmt::format("expected a finite number, got {:g}; give a finite value", v));
    }
    return v;
  }

  double number_in(const toml::node& n, const std::string& key, const Range& r,
                   std::string_view hint, bool allow_inf = false) const {
    const double v = number(n, key, allow_inf);
    if (!r.contains(v)) {
      fail(n, key, fmt::format("must be {}, got {:g}; {}", r.describe(), v, hint));
    }
    return v;
  }

  std::int64_t integer(const toml::node& n, const std::string& key) const {
    note(n, key);
    if (const auto* i = n.as_integer()) return i->get();
    if (const auto* f = n.as_floating_point()) {
      fail(n, key,
           fmt::format("expected an integer, got a floating-point number ({:g}); write it "
                       "without a decimal point or exponent",
                       f->get()));
    }
    fail(n, key,
         fmt::format("expected an integer, got {}; {}", type_phrase(n.type()),
                     n.is_string() ? "write it without quotes" : "write an integer such as 10"));
  }

  std::int64_t integer_in(const toml::node& n, const std::string& key, std::int64_t lo,
                          std::int64_t hi, std::string_view hint) const {
    const std::int64_t v = integer(n, key);
    if (v < lo || v > hi) {
      const std::string range = hi == std::numeric_limits<std::int64_t>::max()
                                    ? fmt::format(">= {}", lo)
                                    : fmt::format("in [{}, {}]", lo, hi);
      fail(n, key, fmt::format("must be {}, got {}; {}", range, v, hint));
    }
    return v;
  }

  std::string string(const toml::node& n, const std::string& key) const {
    note(n, key);
    if (const auto* s = n.as_string()) return s->get();
    fail(n, key,
         fmt::format("expected a string, got {}; put the value in double quotes",
                     type_phrase(n.type())));
  }

  // A string that must be one of `choices`.
  std::string one_of(const toml::node& n, const std::string& key, const Keys& choices,
                     std::string_view what) const {
    const std::string s = string(n, key);
    if (std::find(choices.begin(), choices.end(), s) != choices.end()) return s;
    const std::string hint = suggestion(s, choices);
    fail(n, key,
         fmt::format("unknown {} \"{}\";{} use {}", what, s, hint.empty() ? "" : hint,
                     quoted_list(choices)));
  }

  // A word of the keyword enum E (model/keywords.hpp); the message lists the allowed words.
  template <class E>
  E keyword(const toml::node& n, const std::string& key, std::string_view what) const {
    const std::string word = one_of(n, key, words_of<E>(), what);
    return *parse_keyword<E>(word);
  }

  bool boolean(const toml::node& n, const std::string& key) const {
    note(n, key);
    if (const auto* b = n.as_boolean()) return b->get();
    fail(n, key,
         fmt::format("expected a boolean, got {}; write true or false (without quotes)",
                     type_phrase(n.type())));
  }

  // A literal 3-vector of numbers, such as the target axes n and m.
  Vec3 literal_vec3(const toml::node& n, const std::string& key) const {
    note(n, key);
    const toml::array* a = n.as_array();
    if (a == nullptr) {
      fail(n, key,
           fmt::format("expected an array of 3 numbers, got {}; write e.g. [0.0, 0.0, 1.0]",
                       type_phrase(n.type())));
    }
    if (a->size() != 3) {
      fail(n, key, fmt::format("expected 3 components, got {}; write [x, y, z]", a->size()));
    }
    Vec3 v;
    for (std::size_t i = 0; i < 3; ++i) {
      v[static_cast<Eigen::Index>(i)] = number((*a)[i], fmt::format("{}[{}]", key, i));
    }
    return v;
  }

  // [lo, hi] with lo < hi, for basin-map axes.
  std::pair<double, double> interval(const toml::node& n, const std::string& key) const {
    const toml::array* a = n.as_array();
    if (a == nullptr || a->size() != 2) {
      fail(n, key,
           fmt::format("expected an array [lo, hi] of 2 numbers, got {}; write e.g. [0.0, 3.14]",
                       a ? fmt::format("{} elements", a->size()) : type_phrase(n.type())));
    }
    const double lo = number((*a)[0], key + "[0]");
    const double hi = number((*a)[1], key + "[1]");
    if (!(lo < hi)) {
      fail(n, key, fmt::format("needs lo < hi, got [{:g}, {:g}]; swap or widen them", lo, hi));
    }
    return {lo, hi};
  }

  // ---- Parameters (docs/MODEL.md#study-config): a literal or a distribution table.

  // `must`, when given, is the set every drawn value must lie in. It is for parameters that
  // are not redrawn by the sampler (gains, wheel inertias), so the whole support of the
  // distribution has to be inside it, not just part of it.
  Distribution scalar_param(const toml::node& n, const std::string& key,
                            const Range* must = nullptr, std::string_view hint = {}) const {
    note(n, key);
    Distribution d;
    if (n.is_integer() || n.is_floating_point()) {
      d = Distribution::literal_of(number(n, key));
    } else if (const toml::table* t = n.as_table()) {
      d = distribution(*t, key);
    } else {
      fail(n, key,
           fmt::format("expected a number or a distribution table, got {}; write e.g. 1.0 or "
                       "{{ dist = \"uniform\", low = 0.5, high = 1.5 }}",
                       type_phrase(n.type())));
    }
    if (must != nullptr) check_support(d, n, key, *must, hint);
    return d;
  }

  // A distribution table `{ dist = "...", ... }`: its kind, then the kind's own keys.
  Distribution distribution(const toml::table& t, const std::string& key) const {
    const toml::node* dn = t.get("dist");
    if (dn == nullptr) {
      fail(t, key,
           fmt::format("a distribution table needs `dist`; add dist = {}",
                       quoted_list(words_of<DistKind>())));
    }
    // No default: a new DistKind must be parsed here.
    switch (keyword<DistKind>(*dn, key + ".dist", "distribution")) {
      case DistKind::literal:
        break;  // a bare number, never a table: keywords<DistKind>() has no word for it
      case DistKind::uniform:
        return uniform_distribution(t, key);
      case DistKind::normal:
        return normal_distribution(t, key);
      case DistKind::lognormal:
        return lognormal_distribution(t, key);
      case DistKind::choice:
        return choice_distribution(t, key);
    }
    return Distribution{};
  }

  // Every value `d` can draw must lie in `r` (see scalar_param). A bound of a uniform or
  // truncated normal may touch an open end of `r`: it is drawn with probability zero.
  void check_support(const Distribution& d, const toml::node& n, const std::string& key,
                     const Range& r, std::string_view hint) const {
    const toml::table* t = n.as_table();
    auto field = [&](std::string_view f) -> const toml::node& {
      const toml::node* x = t ? t->get(f) : nullptr;
      return x ? *x : n;
    };
    switch (d.kind) {
      case Distribution::Kind::literal:
        if (!r.contains(d.value)) {
          fail(n, key, fmt::format("must be {}, got {:g}; {}", r.describe(), d.value, hint));
        }
        return;
      case Distribution::Kind::uniform:
      case Distribution::Kind::normal: {
        if (d.low < r.lo) {
          if (std::isinf(d.low)) {
            fail(n, key,
                 fmt::format("a normal distribution without `low` can draw values that are not "
                             "{}; add low = {:g} to truncate it (values are redrawn, never "
                             "clipped)",
                             r.describe(), r.lo));
          }
          fail(field("low"), key + ".low",
               fmt::format("low = {:g} lets the distribution draw values that are not {}; raise "
                           "low to at least {:g}",
                           d.low, r.describe(), r.lo));
        }
        if (d.high > r.hi) {
          if (std::isinf(d.high)) {
            fail(n, key,
                 fmt::format("a normal distribution without `high` can draw values that are not "
                             "{}; add high = {:g} to truncate it",
                             r.describe(), r.hi));
          }
          fail(field("high"), key + ".high",
               fmt::format("high = {:g} lets the distribution draw values that are not {}; lower "
                           "high to at most {:g}",
                           d.high, r.describe(), r.hi));
        }
        return;
      }
      case Distribution::Kind::lognormal: {
        const Support s = support_of(d);
        if (s.lo < r.lo || s.hi > r.hi) {
          fail(n, key,
               fmt::format("a lognormal distribution draws values in (0, inf), which are not all "
                           "{}; use a uniform or truncated normal distribution",
                           r.describe()));
        }
        return;
      }
      case Distribution::Kind::choice: {
        const toml::array* a = field("values").as_array();
        for (std::size_t i = 0; i < d.values.size(); ++i) {
          if (!r.contains(d.values[i])) {
            fail(a != nullptr && a->get(i) != nullptr ? *a->get(i) : n,
                 fmt::format("{}.values[{}]", key, i),
                 fmt::format("must be {}, got {:g}; {}", r.describe(), d.values[i], hint));
          }
        }
        return;
      }
    }
  }

  // A 3-vector parameter: [x, y, z] whose items are numbers or distribution tables, or one
  // distribution table that every component draws from independently.
  VectorParam vector_param(const toml::node& n, const std::string& key, const Range* must = nullptr,
                           std::string_view hint = {}) const {
    note(n, key);
    VectorParam p;
    if (const toml::array* a = n.as_array()) {
      if (a->size() != 3) {
        fail(n, key, fmt::format("expected 3 components, got {}; write [x, y, z]", a->size()));
      }
      for (std::size_t i = 0; i < 3; ++i) {
        p.comp[i] = scalar_param((*a)[i], fmt::format("{}[{}]", key, i), must, hint);
      }
      return p;
    }
    if (n.is_table()) {
      const Distribution d = scalar_param(n, key, must, hint);
      p.comp = {d, d, d};
      return p;
    }
    fail(n, key,
         fmt::format("expected an array of 3 components or a distribution table, got {}; write "
                     "e.g. [1.0, 2.0, 3.0], or {{ dist = \"normal\", mean = 0.0, sigma = 0.1 }} "
                     "for every component",
                     type_phrase(n.type())));
  }

 private:
  // The field `field` of distribution table t of kind `which`; `all` names the fields it needs.
  const toml::node& need_field(const toml::table& t, const std::string& key, DistKind which,
                               std::string_view field, std::string_view all) const {
    const toml::node* f = t.get(field);
    if (f == nullptr) {
      fail(t, key,
           fmt::format("a {} distribution needs `{}`; give {}", name_of(which), field, all));
    }
    return *f;
  }

  // { dist = "uniform", low, high } with low < high.
  Distribution uniform_distribution(const toml::table& t, const std::string& key) const {
    Distribution d;
    check_keys(t, key, {"dist", "low", "high"}, "a uniform distribution");
    d.kind = Distribution::Kind::uniform;
    d.low = number(need_field(t, key, DistKind::uniform, "low", "low and high"), key + ".low");
    d.high = number(need_field(t, key, DistKind::uniform, "high", "low and high"), key + ".high");
    if (!(d.low < d.high)) {
      fail(*t.get("high"), key + ".high",
           fmt::format("a uniform distribution needs low < high, got low = {:g} and high = "
                       "{:g}; swap them, or write a literal for a fixed value",
                       d.low, d.high));
    }
    return d;
  }

  // { dist = "normal", mean, sigma } and its optional truncation [low, high], which must keep
  // enough probability to draw from by redrawing.
  Distribution normal_distribution(const toml::table& t, const std::string& key) const {
    Distribution d;
    check_keys(t, key, {"dist", "mean", "sigma", "low", "high"}, "a normal distribution");
    d.kind = Distribution::Kind::normal;
    d.mean = number(need_field(t, key, DistKind::normal, "mean", "mean and sigma"), key + ".mean");
    d.sigma = number_in(need_field(t, key, DistKind::normal, "sigma", "mean and sigma"),
                        key + ".sigma", kPositive,
                        "a normal distribution needs sigma > 0; write a literal for a fixed value");
    if (const toml::node* lo = t.get("low")) d.low = number(*lo, key + ".low", true);
    if (const toml::node* hi = t.get("high")) d.high = number(*hi, key + ".high", true);
    if (!(d.low < d.high)) {
      const bool has_high = t.get("high") != nullptr;
      fail(has_high ? *t.get("high") : *t.get("low"), key + (has_high ? ".high" : ".low"),
           fmt::format("the truncation bounds need low < high, got low = {:g} and high = {:g}; "
                       "swap them",
                       d.low, d.high));
    }
    const double mass = normal_mass(d.mean, d.sigma, d.low, d.high);
    if (mass < kMinTruncatedMass) {
      fail(t, key,
           fmt::format("truncating normal(mean {:g}, sigma {:g}) to [{:g}, {:g}] keeps only "
                       "probability {:.2g}, so drawing by redrawing would never end; move the "
                       "bounds towards the mean (or the mean into the bounds)",
                       d.mean, d.sigma, d.low, d.high, mass));
    }
    return d;
  }

  // { dist = "lognormal", median, sigma_log }, whose every draw must be a usable number.
  Distribution lognormal_distribution(const toml::table& t, const std::string& key) const {
    Distribution d;
    check_keys(t, key, {"dist", "median", "sigma_log"}, "a lognormal distribution");
    d.kind = Distribution::Kind::lognormal;
    d.median =
        number_in(need_field(t, key, DistKind::lognormal, "median", "median and sigma_log"),
                  key + ".median", kPositive, "the median of a lognormal distribution is positive");
    d.sigma_log =
        number_in(need_field(t, key, DistKind::lognormal, "sigma_log", "median and sigma_log"),
                  key + ".sigma_log", kNonNegative, "sigma_log is the standard deviation of ln(x)");
    // The normal draws of the sampler reach |Z| <= sqrt(2 ln 2^53) < 8.6 (Box-Muller on
    // 53-bit uniforms), so every draw is finite and positive exactly when
    // |ln median| + 8.6 sigma_log stays inside the range of a double's logarithm.
    if (std::abs(std::log(d.median)) + kMaxNormalDraw * d.sigma_log > kMaxLogDraw) {
      fail(*t.get("sigma_log"), key + ".sigma_log",
           fmt::format("lognormal(median {:g}, sigma_log {:g}) can draw values as large as "
                       "median*exp({:g}*sigma_log) = {:g} or as small as {:g}, which are "
                       "not usable numbers (inf or 0); lower sigma_log (at most {:.4g} for "
                       "this median)",
                       d.median, d.sigma_log, kMaxNormalDraw,
                       d.median * std::exp(kMaxNormalDraw * d.sigma_log),
                       d.median * std::exp(-kMaxNormalDraw * d.sigma_log),
                       (kMaxLogDraw - std::abs(std::log(d.median))) / kMaxNormalDraw));
    }
    return d;
  }

  // { dist = "choice", values = [a, b, ...] }, at least one value.
  Distribution choice_distribution(const toml::table& t, const std::string& key) const {
    Distribution d;
    check_keys(t, key, {"dist", "values"}, "a choice distribution");
    d.kind = Distribution::Kind::choice;
    const toml::node& vn = need_field(t, key, DistKind::choice, "values", "values = [a, b, ...]");
    const toml::array* a = vn.as_array();
    if (a == nullptr) {
      fail(vn, key + ".values",
           fmt::format("expected an array of numbers, got {}; write values = [1.0, 2.0]",
                       type_phrase(vn.type())));
    }
    if (a->empty()) {
      fail(vn, key + ".values",
           "a choice distribution needs at least one value; write values = [1.0, 2.0]");
    }
    for (std::size_t i = 0; i < a->size(); ++i) {
      d.values.push_back(number((*a)[i], fmt::format("{}.values[{}]", key, i)));
    }
    return d;
  }

  std::string path_;
  HomeHint home_hint_;
  mutable std::map<std::string, toml::source_position> positions_;
};

}  // namespace basin::toml_read

namespace basin {

// What a key's reader (io/config_schema.hpp, KeyDecl::read) is given.
struct KeyRead {
  const toml_read::Reader& r;
  const toml::node& node;
  std::string key;  // dotted
};

}  // namespace basin

namespace basin::toml_read {

// The later of two nodes in the document, to point at the second of two conflicting keys.
inline const toml::node& later_of(const toml::node& a, const toml::node& b) {
  return earlier(position_of(a), position_of(b)) ? b : a;
}

}  // namespace basin::toml_read
