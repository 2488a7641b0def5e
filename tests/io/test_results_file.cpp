// Tests of the HDF5 results file (engine/io/results_file.hpp): a 20000-row round trip of
// every RunRecord field, bit-exact; the root attributes; chunking, compression and dtypes
// checked through the raw HDF5 API (independently of the reader under test); units and
// descriptions; optional gyrostat and sweep datasets; tables; and the reader's refusals.
#include <hdf5.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "io/journal.hpp"
#include "io/results_file.hpp"
#include "perturb/registry.hpp"
#include "support/scratch.hpp"

namespace fs = std::filesystem;
using namespace basin;

namespace {

struct Scratch : test::Scratch {
  Scratch() : test::Scratch("basin_results") {}
};

// splitmix64: a fixed, portable generator, so the synthetic records are the same everywhere.
struct Rng {
  std::uint64_t s;
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform(double lo, double hi) {
    return lo + (hi - lo) * static_cast<double>(next() >> 11) * 0x1.0p-53;
  }
  // Mostly ordinary values, sometimes values that a lossy path would change: -0, subnormals,
  // infinities, extremes, and raw random bit patterns (which include NaNs with payloads).
  double tricky() {
    switch (next() % 16) {
      case 0:
        return -0.0;
      case 1:
        return std::numeric_limits<double>::denorm_min() * static_cast<double>(next() % 1000);
      case 2:
        return -std::numeric_limits<double>::infinity();
      case 3:
        return std::numeric_limits<double>::max();
      case 4: {
        const std::uint64_t bits = next();
        double d;
        std::memcpy(&d, &bits, sizeof d);
        return d;
      }
      default:
        return uniform(-10.0, 10.0);
    }
  }
};

RunRecord synthetic(std::uint64_t row, Rng& g) {
  RunRecord r;
  r.index = row % 5000;
  r.sweep_index = static_cast<std::int32_t>(row / 5000);
  for (double& x : r.alpha0) x = g.tricky();
  for (double& x : r.beta0) x = g.tricky();
  for (double& x : r.omega_rel0) x = g.tricky();
  for (double& x : r.inertia) x = g.tricky();
  for (double& x : r.model_inertia) x = g.tricky();
  r.K = g.tricky();
  r.kd = g.tricky();
  for (double& x : r.wheel_inertia) x = g.tricky();
  for (double& x : r.wheel_momentum0) x = g.tricky();
  r.out.outcome = static_cast<basin::Outcome>(g.next() % 6);
  r.out.certified =
      r.out.outcome == basin::Outcome::converged ? static_cast<std::int32_t>(g.next() % 2) : 0;
  r.out.t_settle = r.out.outcome == basin::Outcome::converged
                       ? g.uniform(0.0, 200.0)
                       : std::numeric_limits<double>::quiet_NaN();
  r.out.t_end = g.tricky();
  r.out.err_n_final = g.tricky();
  r.out.err_m_final = g.tricky();
  r.out.V0 = g.tricky();
  r.out.V_final = g.tricky();
  r.out.invariant_drift = g.tricky();
  for (double& x : r.out.alpha_final) x = g.tricky();
  for (double& x : r.out.beta_final) x = g.tricky();
  for (double& x : r.out.omega_rel_final) x = g.tricky();
  for (double& x : r.out.wheel_momentum_final) x = g.tricky();
  r.out.n_steps = static_cast<std::int64_t>(g.next() >> 20);
  r.out.n_rhs = static_cast<std::int64_t>(g.next() >> 1);  // up to 2^63 - 1
  r.wall_seconds = g.uniform(0.0, 1.0);
  for (double& x : r.n) x = g.tricky();  // drawn last: the other fields keep their values
  for (double& x : r.m) x = g.tricky();
  return r;
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}
template <std::size_t N>
bool same_bits(const double (&a)[N], const double (&b)[N]) {
  return std::memcmp(a, b, sizeof a) == 0;
}

// Field by field, written out here independently of the library's field table, so that a
// field the table forgets is caught. Gyrostat and sweep fields are compared only when stored;
// otherwise they must come back as the RunRecord default.
void check_record(const RunRecord& got, const RunRecord& want, bool gyrostat, bool sweep,
                  bool target = false) {
  const RunRecord def{};
  CHECK(same_bits(got.n, target ? want.n : def.n));
  CHECK(same_bits(got.m, target ? want.m : def.m));
  CHECK(got.index == want.index);
  CHECK(got.sweep_index == (sweep ? want.sweep_index : def.sweep_index));
  CHECK(got.pad_ == def.pad_);
  CHECK(same_bits(got.alpha0, want.alpha0));
  CHECK(same_bits(got.beta0, want.beta0));
  CHECK(same_bits(got.omega_rel0, want.omega_rel0));
  CHECK(same_bits(got.inertia, want.inertia));
  CHECK(same_bits(got.model_inertia, want.model_inertia));
  CHECK(same_bits(got.K, want.K));
  CHECK(same_bits(got.kd, want.kd));
  CHECK(same_bits(got.wheel_inertia, gyrostat ? want.wheel_inertia : def.wheel_inertia));
  CHECK(same_bits(got.wheel_momentum0, gyrostat ? want.wheel_momentum0 : def.wheel_momentum0));
  CHECK(got.out.outcome == want.out.outcome);
  CHECK(got.out.certified == want.out.certified);
  CHECK(same_bits(got.out.t_settle, want.out.t_settle));
  CHECK(same_bits(got.out.t_end, want.out.t_end));
  CHECK(same_bits(got.out.err_n_final, want.out.err_n_final));
  CHECK(same_bits(got.out.err_m_final, want.out.err_m_final));
  CHECK(same_bits(got.out.V0, want.out.V0));
  CHECK(same_bits(got.out.V_final, want.out.V_final));
  CHECK(same_bits(got.out.invariant_drift, want.out.invariant_drift));
  CHECK(same_bits(got.out.alpha_final, want.out.alpha_final));
  CHECK(same_bits(got.out.beta_final, want.out.beta_final));
  CHECK(same_bits(got.out.omega_rel_final, want.out.omega_rel_final));
  CHECK(same_bits(got.out.wheel_momentum_final,
                  gyrostat ? want.out.wheel_momentum_final : def.out.wheel_momentum_final));
  CHECK(got.out.n_steps == want.out.n_steps);
  CHECK(got.out.n_rhs == want.out.n_rhs);
  CHECK(same_bits(got.wall_seconds, want.wall_seconds));
}

const std::string kConfig =
    "# A study config with \"quotes\", a backslash \\ and UTF-8: Θ̂ ω₀\n"
    "[study]\nname = \"roundtrip\"\nsamples = 5000\nseed = 1979\n";

std::vector<RunRecord> make_journal(const std::string& path, std::size_t n) {
  JournalHeader h;
  h.config_text = kConfig;
  h.seed = 1979;
  h.rows_total = n;
  h.engine_version = "0.1.0-test";
  ResultsJournal j = ResultsJournal::create(path, h);
  Rng g{42};
  std::vector<RunRecord> recs;
  recs.reserve(n);
  for (std::size_t i = 0; i < n; ++i) recs.push_back(synthetic(i, g));
  // Uneven appends, as the study pipeline makes them.
  for (std::size_t first = 0; first < n;) {
    const std::size_t k = std::min<std::size_t>(n - first, 1 + (first * 7919) % 3001);
    j.append(recs.data() + first, k);
    first += k;
  }
  return recs;
}

ResultsMeta meta_for(std::size_t n, bool gyrostat, bool sweep, bool target = false) {
  ResultsMeta m;
  m.config_text = kConfig;
  m.seed = 1979;
  m.n_samples = n;
  m.engine_version = "0.1.0-test";
  m.gyrostat = gyrostat;
  m.sweep = sweep;
  m.target = target;
  return m;
}

std::vector<Table> some_tables() {
  std::vector<Table> t;
  Table summary;
  summary.group = "/summary";
  summary.attrs = {{"count_converged", std::int64_t{123}},
                   {"p_converged", 0.615},
                   {"ci_method", std::string("wilson")}};
  t.push_back(summary);

  Table eq;
  eq.group = "/equilibria";
  Column alpha;
  alpha.name = "alpha";
  alpha.f64 = {0, 0, 1, 0, 0, -1};
  alpha.shape = {2, 3};
  alpha.description = "orbital z axis in body frame";
  Column U;
  U.name = "U";
  U.f64 = {0.0, 12.5};
  U.units = "J";
  Column target;
  target.name = "is_target";
  target.i64 = {1, 0};
  eq.columns = {alpha, U, target};
  eq.attrs = {{"morse_ok", std::int64_t{1}}};
  t.push_back(eq);

  Table map;
  map.group = "/basin_maps/err_n0";  // a nested group: /basin_maps is created on the way
  Column n;
  n.name = "n";
  n.i64 = {1, 2, 3, 4, 5, 6};
  n.shape = {2, 3};
  Column empty;  // a table with no rows still gets its (empty) dataset
  empty.name = "nothing";
  empty.integer = true;
  map.columns = {n, empty};
  map.attrs = {{"x", std::string("err_n0")}, {"confidence", 0.95}};
  t.push_back(map);
  return t;
}

// Raw HDF5 inspection, independent of ResultsReader.
struct RawFile {
  hid_t f;
  explicit RawFile(const std::string& p) : f(H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT)) {
    REQUIRE(f >= 0);
  }
  ~RawFile() { H5Fclose(f); }
};

struct DatasetLayout {
  bool chunked = false;
  std::vector<hsize_t> chunk;
  bool deflate = false, shuffle = false;
  unsigned deflate_level = 0;
  H5T_class_t cls = H5T_NO_CLASS;
  std::size_t type_size = 0;
};

DatasetLayout layout_of(hid_t file, const std::string& path) {
  DatasetLayout L;
  const hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  REQUIRE(d >= 0);
  const hid_t dcpl = H5Dget_create_plist(d);
  L.chunked = H5Pget_layout(dcpl) == H5D_CHUNKED;
  if (L.chunked) {
    L.chunk.resize(8);
    const int nd = H5Pget_chunk(dcpl, 8, L.chunk.data());
    L.chunk.resize(static_cast<std::size_t>(nd));
  }
  const int nf = H5Pget_nfilters(dcpl);
  for (int i = 0; i < nf; ++i) {
    unsigned flags = 0, cd[8] = {};
    std::size_t ncd = 8;
    char name[64];
    unsigned cfg = 0;
    const H5Z_filter_t id =
        H5Pget_filter2(dcpl, static_cast<unsigned>(i), &flags, &ncd, cd, sizeof name, name, &cfg);
    if (id == H5Z_FILTER_DEFLATE) {
      L.deflate = true;
      L.deflate_level = ncd > 0 ? cd[0] : 0;
    }
    if (id == H5Z_FILTER_SHUFFLE) L.shuffle = true;
  }
  const hid_t t = H5Dget_type(d);
  L.cls = H5Tget_class(t);
  L.type_size = H5Tget_size(t);
  H5Tclose(t);
  H5Pclose(dcpl);
  H5Dclose(d);
  return L;
}

}  // namespace

TEST_CASE("results file: 20000-row round trip of every field, bit-exact") {
  Scratch s;
  const std::size_t n = 20000;
  const std::string jp = s.file("rt.partial"), hp = s.file("rt.h5.tmp");
  const std::vector<RunRecord> recs = make_journal(jp, n);
  JournalHeader h;
  const ResultsJournal j = ResultsJournal::open_existing(jp, h);
  REQUIRE(j.rows() == n);

  const auto t0 = std::chrono::steady_clock::now();
  write_results_file(hp, meta_for(n, true, true, true), j, some_tables());
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Sections rerun the test case from the top; report the timing once.
  static bool reported = false;
  if (!std::exchange(reported, true))
    WARN("wrote " << n << " rows in " << secs << " s; journal " << fs::file_size(jp) / 1024
                  << " KiB, HDF5 " << fs::file_size(hp) / 1024 << " KiB");

  const ResultsReader r(hp);
  CHECK(r.complete());
  CHECK(r.n_rows() == n);

  SECTION("root attributes") {
    CHECK(r.attr_string("/", "format") == "basin-results");
    CHECK(r.attr_int("/", "format_version") == kFormatVersion);
    CHECK(r.attr_string("/", "engine_version") == "0.1.0-test");
    CHECK(r.attr_string("/", "config") == kConfig);
    CHECK(r.attr_int("/", "seed") == 1979);
    CHECK(r.attr_int("/", "n_samples") == static_cast<std::int64_t>(n));
    CHECK(r.attr_int("/", "complete") == 1);
    const std::string created = r.attr_string("/", "created_utc");
    CHECK(std::regex_match(created, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)")));
    CHECK(r.has_attr("/", "config"));
    CHECK_FALSE(r.has_attr("/", "no_such_attribute"));
    CHECK_FALSE(r.has_attr("/no/such/group", "x"));
    CHECK_THROWS_AS(r.attr_int("/", "config"), std::runtime_error);   // a string
    CHECK_THROWS_AS(r.attr_string("/", "seed"), std::runtime_error);  // an integer
    CHECK_THROWS_AS(r.attr_double("/", "missing"), std::runtime_error);
    CHECK(r.attr_double("/", "format_version") == kFormatVersion);  // ints convert
  }

  SECTION("every field through read_f64 / read_i64, with shapes") {
    // Written out independently of the library's field table.
    auto rows_f64 = [&](const char* name, auto member, std::size_t width) {
      INFO(name);
      const std::vector<double> v = r.read_f64(std::string("/samples/") + name);
      REQUIRE(v.size() == n * width);
      std::size_t bad = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const double* p = member(recs[i]);
        for (std::size_t k = 0; k < width; ++k) bad += same_bits(v[i * width + k], p[k]) ? 0 : 1;
      }
      CHECK(bad == 0);
    };
    rows_f64(
        "alpha0", [](const RunRecord& x) { return x.alpha0; }, 3);
    rows_f64(
        "beta0", [](const RunRecord& x) { return x.beta0; }, 3);
    rows_f64(
        "omega_rel0", [](const RunRecord& x) { return x.omega_rel0; }, 3);
    rows_f64(
        "inertia", [](const RunRecord& x) { return x.inertia; }, 9);
    rows_f64(
        "model_inertia", [](const RunRecord& x) { return x.model_inertia; }, 9);
    rows_f64(
        "K", [](const RunRecord& x) { return &x.K; }, 1);
    rows_f64(
        "kd", [](const RunRecord& x) { return &x.kd; }, 1);
    rows_f64(
        "wheel_inertia", [](const RunRecord& x) { return x.wheel_inertia; }, 3);
    rows_f64(
        "wheel_momentum0", [](const RunRecord& x) { return x.wheel_momentum0; }, 3);
    rows_f64(
        "t_settle", [](const RunRecord& x) { return &x.out.t_settle; }, 1);
    rows_f64(
        "t_end", [](const RunRecord& x) { return &x.out.t_end; }, 1);
    rows_f64(
        "err_n_final", [](const RunRecord& x) { return &x.out.err_n_final; }, 1);
    rows_f64(
        "err_m_final", [](const RunRecord& x) { return &x.out.err_m_final; }, 1);
    rows_f64(
        "V0", [](const RunRecord& x) { return &x.out.V0; }, 1);
    rows_f64(
        "V_final", [](const RunRecord& x) { return &x.out.V_final; }, 1);
    rows_f64(
        "invariant_drift", [](const RunRecord& x) { return &x.out.invariant_drift; }, 1);
    rows_f64(
        "alpha_final", [](const RunRecord& x) { return x.out.alpha_final; }, 3);
    rows_f64(
        "beta_final", [](const RunRecord& x) { return x.out.beta_final; }, 3);
    rows_f64(
        "omega_rel_final", [](const RunRecord& x) { return x.out.omega_rel_final; }, 3);
    rows_f64(
        "wheel_momentum_final", [](const RunRecord& x) { return x.out.wheel_momentum_final; }, 3);

    const std::vector<double> wall = r.read_f64("/diagnostics/wall_seconds");
    REQUIRE(wall.size() == n);
    for (std::size_t i = 0; i < n; ++i) REQUIRE(same_bits(wall[i], recs[i].wall_seconds));
    CHECK_FALSE(r.exists("/samples/wall_seconds"));  // not reproducible: kept out of /samples

    auto rows_i64 = [&](const char* name, auto member) {
      INFO(name);
      const std::vector<std::int64_t> v = r.read_i64(std::string("/samples/") + name);
      REQUIRE(v.size() == n);
      std::size_t bad = 0;
      for (std::size_t i = 0; i < n; ++i) bad += v[i] == member(recs[i]) ? 0 : 1;
      CHECK(bad == 0);
    };
    rows_i64("index", [](const RunRecord& x) { return static_cast<std::int64_t>(x.index); });
    rows_i64("sweep_index", [](const RunRecord& x) { return std::int64_t{x.sweep_index}; });
    rows_i64("outcome",
             [](const RunRecord& x) { return static_cast<std::int64_t>(x.out.outcome); });
    rows_i64("certified", [](const RunRecord& x) { return std::int64_t{x.out.certified}; });
    rows_i64("n_steps", [](const RunRecord& x) { return x.out.n_steps; });
    rows_i64("n_rhs", [](const RunRecord& x) { return x.out.n_rhs; });
    CHECK_THROWS_AS(r.read_i64("/samples/t_settle"), std::runtime_error);  // not integer
    // read_f64 converts integer datasets.
    const std::vector<double> oc = r.read_f64("/samples/outcome");
    for (std::size_t i = 0; i < n; i += 101)
      CHECK(oc[i] == static_cast<std::int64_t>(recs[i].out.outcome));

    using V = std::vector<std::size_t>;
    CHECK(r.shape("/samples/index") == V{n});
    CHECK(r.shape("/samples/alpha0") == V{n, 3});
    CHECK(r.shape("/samples/inertia") == V{n, 3, 3});
    CHECK(r.shape("/samples/model_inertia") == V{n, 3, 3});
    CHECK(r.shape("/samples/outcome") == V{n});
    CHECK(r.shape("/samples/wheel_momentum_final") == V{n, 3});

    // Streaming reads agree with whole reads.
    const std::vector<double> part = r.read_rows_f64("/samples/inertia", 12345, 7);
    const std::vector<double> all = r.read_f64("/samples/inertia");
    REQUIRE(part.size() == 63);
    for (std::size_t k = 0; k < 63; ++k) CHECK(same_bits(part[k], all[12345 * 9 + k]));
    CHECK_THROWS_AS(r.read_rows_f64("/samples/K", n - 1, 2), std::out_of_range);
  }

  SECTION("read_record and read_records reproduce every stored field") {
    for (std::uint64_t row = 0; row < n; row += 97) {
      INFO("row " << row);
      check_record(r.read_record(row), recs[row], true, true, true);
    }
    check_record(r.read_record(n - 1), recs[n - 1], true, true, true);
    std::vector<RunRecord> block(300);
    r.read_records(8000, block.size(), block.data());  // spans a chunk boundary at 8192
    for (std::size_t i = 0; i < block.size(); ++i)
      check_record(block[i], recs[8000 + i], true, true, true);
    CHECK_THROWS_AS(r.read_record(n), std::out_of_range);
  }

  SECTION("layout: chunked, shuffled, deflated; dtypes; units and descriptions") {
    RawFile raw(hp);
    for (const SampleField& f : sample_fields()) {
      const std::string p = std::string("/") + f.group + "/" + f.name;
      INFO(p);
      const DatasetLayout L = layout_of(raw.f, p);
      CHECK(L.chunked);
      REQUIRE(!L.chunk.empty());
      CHECK(L.chunk[0] == 4096);
      CHECK(L.deflate);
      CHECK(L.deflate_level == static_cast<unsigned>(kDeflateLevel));
      CHECK(L.shuffle);
      CHECK(r.has_attr(p, "description"));
    }
    const DatasetLayout inertia = layout_of(raw.f, "/samples/inertia");
    CHECK(inertia.chunk == std::vector<hsize_t>{4096, 3, 3});
    const DatasetLayout outcome = layout_of(raw.f, "/samples/outcome");
    CHECK(outcome.cls == H5T_ENUM);  // format 3: an int8 enum of the outcome names
    CHECK(outcome.type_size == 1);
    const DatasetLayout certified = layout_of(raw.f, "/samples/certified");
    CHECK(certified.cls == H5T_INTEGER);
    CHECK(certified.type_size == 1);
    for (const char* p : {"/samples/index", "/samples/n_steps", "/samples/n_rhs"}) {
      const DatasetLayout L = layout_of(raw.f, p);
      CHECK(L.cls == H5T_INTEGER);
      CHECK(L.type_size == 8);
    }
    const DatasetLayout t_settle = layout_of(raw.f, "/samples/t_settle");
    CHECK(t_settle.cls == H5T_FLOAT);
    CHECK(t_settle.type_size == 8);

    const std::vector<std::pair<const char*, const char*>> units = {
        {"/samples/omega_rel0", "rad/s"},
        {"/samples/omega_rel_final", "rad/s"},
        {"/samples/inertia", "kg*m^2"},
        {"/samples/model_inertia", "kg*m^2"},
        {"/samples/K", "kg*m^2"},
        {"/samples/kd", "N*m*s"},
        {"/samples/wheel_inertia", "kg*m^2"},
        {"/samples/wheel_momentum0", "N*m*s"},
        {"/samples/wheel_momentum_final", "N*m*s"},
        {"/samples/t_settle", "s"},
        {"/samples/t_end", "s"},
        {"/samples/err_n_final", "rad"},
        {"/samples/err_m_final", "rad"},
        {"/samples/V0", "J"},
        {"/samples/V_final", "J"},
        {"/diagnostics/wall_seconds", "s"}};
    for (const auto& [p, u] : units) {
      INFO(p);
      CHECK(r.attr_string(p, "units") == u);
    }
    for (const char* p :
         {"/samples/alpha0", "/samples/outcome", "/samples/index", "/samples/invariant_drift"}) {
      INFO(p);
      CHECK_FALSE(r.has_attr(p, "units"));  // dimensionless: no units attribute
    }
  }

  SECTION("tables") {
    CHECK(r.list("/summary").empty());
    CHECK(r.attr_int("/summary", "count_converged") == 123);
    CHECK(r.attr_double("/summary", "p_converged") == 0.615);
    CHECK(r.attr_string("/summary", "ci_method") == "wilson");
    const std::vector<std::string> attrs = r.list_attrs("/summary");
    CHECK(attrs == std::vector<std::string>{"ci_method", "count_converged", "p_converged"});

    CHECK(r.list("/equilibria") == std::vector<std::string>{"U", "alpha", "is_target"});
    CHECK(r.shape("/equilibria/alpha") == std::vector<std::size_t>{2, 3});
    CHECK(r.read_f64("/equilibria/alpha") == std::vector<double>{0, 0, 1, 0, 0, -1});
    CHECK(r.attr_string("/equilibria/alpha", "description") == "orbital z axis in body frame");
    CHECK_FALSE(r.has_attr("/equilibria/alpha", "units"));
    CHECK(r.attr_string("/equilibria/U", "units") == "J");
    CHECK(r.read_i64("/equilibria/is_target") == std::vector<std::int64_t>{1, 0});
    CHECK(r.attr_int("/equilibria", "morse_ok") == 1);

    CHECK(r.exists("/basin_maps"));
    CHECK(r.list("/basin_maps") == std::vector<std::string>{"err_n0"});
    CHECK(r.shape("/basin_maps/err_n0/n") == std::vector<std::size_t>{2, 3});
    CHECK(r.read_i64("/basin_maps/err_n0/n") == std::vector<std::int64_t>{1, 2, 3, 4, 5, 6});
    CHECK(r.shape("/basin_maps/err_n0/nothing") == std::vector<std::size_t>{0});
    CHECK(r.read_i64("/basin_maps/err_n0/nothing").empty());
    CHECK(r.attr_string("/basin_maps/err_n0", "x") == "err_n0");
    CHECK(r.attr_double("/basin_maps/err_n0", "confidence") == 0.95);

    const std::vector<std::string> root = r.list("/");
    CHECK(root == std::vector<std::string>{"basin_maps", "diagnostics", "equilibria", "outcome_t",
                                           "samples", "summary"});
    CHECK_THROWS_AS(r.list("/nope"), std::runtime_error);
    CHECK_THROWS_AS(r.read_f64("/samples/nope"), std::runtime_error);
  }
}

TEST_CASE("results file: chunks compressed through a ParallelFor read as H5Dwrite writes them") {
  // The runner's path on several threads (write_results_file with `parallel`): each block's
  // chunks shuffled and deflated by h5::filter_chunk, in any order, and written as they are.
  // 9000 rows: two whole chunks and a partial last one (padded), in two blocks.
  Scratch s;
  const std::size_t n = 9000;
  const std::string jp = s.file("pc.partial");
  make_journal(jp, n);
  JournalHeader h;
  const ResultsJournal j = ResultsJournal::open_existing(jp, h);
  const ResultsMeta meta = meta_for(n, true, true, true);
  write_results_file(s.file("serial.h5"), meta, j, some_tables());
  int jobs = 0;
  const ParallelFor backwards = [&jobs](std::size_t count,
                                        const std::function<void(std::size_t)>& job) {
    for (std::size_t i = count; i-- > 0;) job(i);
    jobs += static_cast<int>(count);
  };
  bool called = false;
  write_results_file(
      s.file("parallel.h5"), meta, j,
      [&] {
        called = true;
        return some_tables();
      },
      false, nullptr, &backwards);
  CHECK(called);
  CHECK(jobs > 0);  // some datasets took the direct path
  const ResultsReader a(s.file("serial.h5")), b(s.file("parallel.h5"));
  for (const std::string group : {"/samples", "/diagnostics"}) {
    for (const std::string& name : a.list(group)) {
      INFO(group << "/" << name);
      const std::string ds = group + "/" + name;
      REQUIRE(b.exists(ds));
      CHECK(a.shape(ds) == b.shape(ds));
      if (name == "xyz" || name == "xyz_col") continue;  // string labels
      const std::vector<double> va = a.read_f64(ds), vb = b.read_f64(ds);
      REQUIRE(va.size() == vb.size());
      CHECK(std::memcmp(va.data(), vb.data(), va.size() * sizeof(double)) == 0);
    }
  }
  CHECK(b.attr_int("/summary", "count_converged") == a.attr_int("/summary", "count_converged"));
  CHECK(b.complete());
}

TEST_CASE("results file: the field table covers every byte of RunRecord but pad_") {
  // A member added to RunRecord without a row in sample_fields() would silently not be
  // stored; this catches it. The perturbation slots are stored by perturbation_fields(), which
  // the next test checks.
  std::vector<int> owner(sizeof(RunRecord), 0);
  auto claim = [&](std::size_t off, std::size_t bytes) {
    for (std::size_t b = off; b < off + bytes; ++b) ++owner[b];
  };
  for (const SampleField& f : sample_fields()) {
    const std::size_t elem = f.mem == SampleField::MemType::i32 ? 4 : 8;
    REQUIRE(f.offset + f.width * elem <= sizeof(RunRecord));
    claim(f.offset, f.width * elem);
  }
  claim(offsetof(RunRecord, pad_), sizeof(RunRecord::pad_));
  claim(offsetof(RunRecord, perturbation), sizeof(RunRecord::perturbation));
  std::size_t unowned = 0, shared = 0;
  for (int c : owner) {
    unowned += c == 0 ? 1 : 0;
    shared += c > 1 ? 1 : 0;
  }
  CHECK(unowned == 0);
  CHECK(shared == 0);
}

TEST_CASE("results file: every perturbation, all active at once, fits the record's slots") {
  // A study with every registered perturbation switched on: their recorded fields must lie
  // inside RunRecord::perturbation without overlapping.
  basin::StudyConfig cfg;
  for (const basin::PerturbationKind* k : basin::perturbation_kinds()) {
    for (const basin::ParamDecl& d : k->params()) {
      cfg.perturbation_params.push_back({k->key(d.key), basin::VectorParam{}, d.is_vector});
    }
  }
  std::vector<int> owner(basin::kPerturbationSlots * sizeof(double), 0);
  const std::size_t base = offsetof(RunRecord, perturbation);
  std::size_t n_fields = 0;
  for (const SampleField& f : basin::perturbation_fields(cfg)) {
    REQUIRE(f.offset >= base);
    REQUIRE(f.offset + f.width * sizeof(double) <= base + sizeof(RunRecord::perturbation));
    for (std::size_t b = f.offset - base; b < f.offset - base + f.width * sizeof(double); ++b)
      ++owner[b];
    ++n_fields;
  }
  CHECK(n_fields >= 2);
  for (int c : owner) CHECK(c <= 1);
}

TEST_CASE("results file: gyrostat and sweep datasets only when the study has them") {
  Scratch s;
  const std::size_t n = 300;
  const std::string jp = s.file("rigid.partial"), hp = s.file("rigid.h5");
  const std::vector<RunRecord> recs = make_journal(jp, n);
  JournalHeader h;
  const ResultsJournal j = ResultsJournal::open_existing(jp, h);
  write_results_file(hp, meta_for(n, false, false), j, {});
  const ResultsReader r(hp);
  for (const char* p :
       {"/samples/wheel_inertia", "/samples/wheel_momentum0", "/samples/wheel_momentum_final",
        "/samples/sweep_index", "/samples/n", "/samples/m"}) {
    INFO(p);
    CHECK_FALSE(r.exists(p));
  }
  CHECK(r.exists("/samples/alpha0"));
  for (std::uint64_t row = 0; row < n; row += 13)
    check_record(r.read_record(row), recs[row], false, false);

  // Fewer rows than a chunk: the chunk shrinks to the row count.
  RawFile raw(hp);
  const DatasetLayout L = layout_of(raw.f, "/samples/alpha0");
  CHECK(L.chunk == std::vector<hsize_t>{n, 3});

  const std::string gp = s.file("gyro.h5");
  write_results_file(gp, meta_for(n, true, false), j, {});
  const ResultsReader g(gp);
  CHECK(g.exists("/samples/wheel_momentum_final"));
  CHECK_FALSE(g.exists("/samples/sweep_index"));
  check_record(g.read_record(7), recs[7], true, false);
}

TEST_CASE("results file: an empty journal gives a valid file with zero rows") {
  Scratch s;
  const std::string jp = s.file("empty.partial"), hp = s.file("empty.h5");
  JournalHeader h;
  h.config_text = kConfig;
  const ResultsJournal j = ResultsJournal::create(jp, h);
  write_results_file(hp, meta_for(0, false, false), j, {});
  const ResultsReader r(hp);
  CHECK(r.complete());
  CHECK(r.n_rows() == 0);
  CHECK(r.shape("/samples/inertia") == std::vector<std::size_t>{0, 3, 3});
  CHECK(r.read_f64("/samples/t_settle").empty());
  CHECK_THROWS_AS(r.read_record(0), std::out_of_range);
}

TEST_CASE("results file: the writer overwrites its target and rejects malformed tables") {
  Scratch s;
  const std::string jp = s.file("w.partial"), hp = s.file("w.h5.tmp");
  make_journal(jp, 50);
  JournalHeader h;
  const ResultsJournal j = ResultsJournal::open_existing(jp, h);
  { std::ofstream(hp) << "stale temporary from a crashed writer"; }
  write_results_file(hp, meta_for(50, false, false), j, {});
  CHECK(ResultsReader(hp).n_rows() == 50);

  Table bad;
  bad.group = "/equilibria";
  Column c;
  c.name = "alpha";
  c.f64 = {1, 2, 3, 4};
  c.shape = {2, 3};  // holds 6, given 4
  bad.columns = {c};
  try {
    write_results_file(hp, meta_for(50, false, false), j, {bad});
    FAIL("a column whose shape does not match its data was accepted");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find(hp) != std::string::npos);
    CHECK(std::string(e.what()).find("alpha") != std::string::npos);
  }
  Table clash;
  clash.group = "/samples";
  CHECK_THROWS_AS(write_results_file(hp, meta_for(50, false, false), j, {clash}),
                  std::runtime_error);
  // A file left by a failed writer is marked incomplete, or is not a results file at all.
  bool incomplete_or_unreadable = false;
  try {
    incomplete_or_unreadable = !ResultsReader(hp).complete();
  } catch (const std::runtime_error&) {
    incomplete_or_unreadable = true;
  }
  CHECK(incomplete_or_unreadable);
}

TEST_CASE("results reader: refuses what is not a basin results file, naming it") {
  Scratch s;
  auto refuses = [](const std::string& p) {
    try {
      ResultsReader r(p);
      FAIL("opened " << p);
    } catch (const std::runtime_error& e) {
      CHECK(std::string(e.what()).find(p) != std::string::npos);
    }
  };
  refuses(s.file("missing.h5"));
  const std::string text = s.file("text.h5");
  { std::ofstream(text) << "not hdf5"; }
  refuses(text);

  // A valid HDF5 file that is not a basin file.
  const std::string other = s.file("other.h5");
  {
    const hid_t f = H5Fcreate(other.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    REQUIRE(f >= 0);
    H5Fclose(f);
  }
  refuses(other);

  // A basin file from a newer format version.
  const std::string jp = s.file("v.partial"), newer = s.file("newer.h5");
  make_journal(jp, 5);
  JournalHeader h;
  const ResultsJournal j = ResultsJournal::open_existing(jp, h);
  write_results_file(newer, meta_for(5, false, false), j, {});
  {
    const hid_t f = H5Fopen(newer.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    REQUIRE(f >= 0);
    const hid_t a = H5Aopen(f, "format_version", H5P_DEFAULT);
    const std::int64_t v = kFormatVersion + 1;
    REQUIRE(H5Awrite(a, H5T_NATIVE_INT64, &v) >= 0);
    H5Aclose(a);
    H5Fclose(f);
  }
  refuses(newer);
}

namespace {

// Opens PATH read-write, applies `damage` to it, closes it.
template <class Fn>
void damage_file(const std::string& path, Fn&& damage) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  REQUIRE(f >= 0);
  damage(f);
  REQUIRE(H5Fclose(f) >= 0);
}

// Adds dataset `name` of `rows` rows of doubles (or int8 when `int8`), zero-filled.
void add_dataset(hid_t f, const char* name, hsize_t rows, bool int8 = false) {
  const hid_t space = H5Screate_simple(1, &rows, nullptr);
  const hid_t d = H5Dcreate2(f, name, int8 ? H5T_STD_I8LE : H5T_IEEE_F64LE, space, H5P_DEFAULT,
                             H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(d >= 0);
  std::vector<double> zeros(rows, 0.0);
  if (rows > 0) {
    REQUIRE(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, zeros.data()) >= 0);
  }
  H5Dclose(d);
  H5Sclose(space);
}

void replace_dataset(hid_t f, const char* name, hsize_t rows, bool int8 = false) {
  REQUIRE(H5Ldelete(f, name, H5P_DEFAULT) >= 0);
  add_dataset(f, name, rows, int8);
}

std::string open_error(const std::string& path) {
  try {
    const ResultsReader r(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("results file: the reader refuses a damaged structure and names what is damaged") {
  Scratch s;
  const std::size_t n = 100;
  const std::string jp = s.file("d.partial"), good = s.file("good.h5");
  make_journal(jp, n);
  JournalHeader h;
  const ResultsJournal j = ResultsJournal::open_existing(jp, h);
  write_results_file(good, meta_for(n, false, false), j, some_tables());
  REQUIRE(open_error(good).empty());

  struct Case {
    const char* what;
    std::function<void(hid_t)> damage;
    const char* message;
  };
  const std::vector<Case> cases = {
      {"a /samples dataset deleted",
       [](hid_t f) { REQUIRE(H5Ldelete(f, "/samples/outcome", H5P_DEFAULT) >= 0); },
       "/samples/outcome is missing"},
      {"a /samples dataset cut short", [](hid_t f) { replace_dataset(f, "/samples/t_end", 50); },
       "/samples/t_end has shape (50,), expected (100,)"},
      {"a /samples dataset of another dtype",
       [](hid_t f) { replace_dataset(f, "/samples/outcome", 100, false); },
       "/samples/outcome has the wrong dtype"},
      {"a /diagnostics dataset deleted",
       [](hid_t f) { REQUIRE(H5Ldelete(f, "/diagnostics/wall_seconds", H5P_DEFAULT) >= 0); },
       "/diagnostics/wall_seconds is missing"},
      {"n_samples deleted", [](hid_t f) { REQUIRE(H5Adelete(f, "n_samples") >= 0); },
       "n_samples is missing"},
      {"the config deleted", [](hid_t f) { REQUIRE(H5Adelete(f, "config") >= 0); },
       "config is missing"},
      {"a table column cut short", [](hid_t f) { replace_dataset(f, "/equilibria/U", 1); },
       "/equilibria/"},
      {"a dataset of another length among /samples' others",
       [](hid_t f) { add_dataset(f, "/samples/extra_field", 7); }, "/samples/extra_field"},
  };
  for (const Case& c : cases) {
    INFO(c.what);
    const std::string bad = s.file("bad.h5");
    fs::copy_file(good, bad, fs::copy_options::overwrite_existing);
    damage_file(bad, c.damage);
    const std::string e = open_error(bad);
    CHECK_THAT(e, Catch::Contains("damaged") && Catch::Contains(c.message) && Catch::Contains(bad));
  }

  // What the study stores beyond the always-stored fields is checked on request.
  const ResultsReader r(good);
  CHECK_NOTHROW(r.check_sample_fields(false, false, {}));
  CHECK_THROWS_WITH(r.check_sample_fields(true, false, {}),
                    Catch::Contains("/samples/wheel_inertia is missing"));
  CHECK_THROWS_WITH(r.check_sample_fields(false, true, {}),
                    Catch::Contains("/samples/sweep_index is missing"));
}

TEST_CASE("results file: an exclusive write never follows or replaces an existing path") {
  Scratch s;
  const std::string jp = s.file("x.partial");
  make_journal(jp, 10);
  JournalHeader h;
  const ResultsJournal j = ResultsJournal::open_existing(jp, h);
  const std::string victim = s.file("victim.txt"), link = s.file("out.h5.tmp");
  { std::ofstream(victim) << "precious"; }
  fs::create_symlink(victim, link);
  CHECK_THROWS_AS(write_results_file(link, meta_for(10, false, false), j, {}, true),
                  std::runtime_error);
  std::ifstream in(victim);
  std::string content;
  in >> content;
  CHECK(content == "precious");
  fs::remove(link);
  CHECK_NOTHROW(write_results_file(link, meta_for(10, false, false), j, {}, true));
  CHECK(open_error(link).empty());
}

TEST_CASE("results file: a part file's record digests cover every stored field and the row") {
  Scratch s;
  const std::size_t n = 300;
  const std::string jp = s.file("part.partial"), hp = s.file("part.h5");
  const std::vector<RunRecord> recs = make_journal(jp, n);
  JournalHeader h;
  const ResultsJournal j = ResultsJournal::open_existing(jp, h);
  ResultsMeta meta = meta_for(n, true, true, true);
  meta.part_blocks = {{1000, 1100}, {6000, 6200}};  // two blocks of global rows
  write_results_file(hp, meta, j, {});
  const ResultsReader r(hp);
  const std::vector<SampleField> fields = stored_sample_fields(true, true, true, {});
  const RecordKey key = record_key(meta.config_text, meta.seed);
  std::vector<RunRecord> back(n);
  r.read_records(0, n, back.data());
  const std::vector<std::uint64_t> d = r.read_rows_u64("/part/record_digest", 0, n);
  REQUIRE(d.size() == n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint64_t row = i < 100 ? 1000 + i : 6000 + (i - 100);
    CHECK(d[i] == stored_record_digest(key, row, back[i], fields));
    // Any stored field, the row or the study changes it.
    CHECK(d[i] != stored_record_digest(key, row + 1, back[i], fields));
    CHECK(d[i] != stored_record_digest(record_key(meta.config_text, 1), row, back[i], fields));
  }
  for (const SampleField& f : fields) {
    RunRecord edited = back[7];
    reinterpret_cast<unsigned char*>(&edited)[f.offset] ^= 0x01;
    CAPTURE(f.name);
    CHECK(stored_record_digest(key, 1007, edited, fields) != d[7]);
  }
  // A file without part blocks has no digests.
  write_results_file(s.file("whole.h5"), meta_for(n, true, true, true), j, {});
  CHECK_FALSE(ResultsReader(s.file("whole.h5")).exists("/part/record_digest"));
  (void)recs;
}
