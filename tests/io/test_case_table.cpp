// Case tables ([cases] file, docs/MODEL.md#case-tables): the content hash is SHA-256 (FIPS 180-4
// test vectors); a CSV or HDF5 table reads into rows × columns doubles; each bad cell or column
// is refused naming the file, the row and the column; the reader checks the table against the
// study (unknown keys with did-you-mean, keys the study does not draw, ranges, the row count);
// and a sample of a study with a table takes its row's cells for the keys the table fixes and
// exactly the draws of the study without the table for every other key.
#include <hdf5.h>

#include <catch2/catch.hpp>
#include <cstring>
#include <fstream>
#include <string>

#include "io/case_table.hpp"
#include "io/config_reader.hpp"
#include "io/h5.hpp"
#include "model/record.hpp"
#include "study/sample.hpp"
#include "support/scratch.hpp"

using namespace basin;

namespace {

struct Scratch : test::Scratch {
  Scratch() : test::Scratch("basin_cases") {}
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(file(name), std::ios::binary) << text;
    return file(name);
  }
};

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

const std::string kStudy =
    "[plant]\ninertia = [{ dist = \"uniform\", low = 3.5, high = 4.5 }, 5.0, 6.0]\n"
    "[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\n"
    "K = { dist = \"uniform\", low = 10.0, high = 20.0 }\n"
    "[actuator]\ntorque_max = { dist = \"uniform\", low = 0.5, high = 1.5 }\n"
    "[disturbance]\ntorque_body = [0.0, 1e-4, 0.0]\n";

StudyConfig study_with(const Scratch& s, const std::string& table, const std::string& extra = "") {
  s.write("cases.csv", table);
  const std::string path =
      s.write("study.toml", kStudy + extra + "[cases]\nfile = \"cases.csv\"\n");
  return read_study_config(path);
}

}  // namespace

TEST_CASE("case tables: the content hash is SHA-256", "[cases]") {
  CHECK(sha256_hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  CHECK(sha256_hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(sha256_hex(std::string(55, 'x')) ==
        "d5e285683cd4efc02d021a5c62014694958901005d6f71e89e0989fac77e4072");
  CHECK(sha256_hex(std::string(64, 'x')) ==
        "7ce100971f64e7001e8fe5a51973ecdfe1ced42befe7ee8d5fd6219506b5393c");
  CHECK(sha256_hex(std::string(1000, 'a')) ==
        "41edece42d63e8d9bf515a9ba6932e1c20cbc9f5a5d134645adb5db1b9737ea3");
}

TEST_CASE("case tables: CSV cells read exactly, and bad cells name file, row and column",
          "[cases]") {
  Scratch s;
  const std::string good =
      s.write("good.csv", "# comment\ncontrol.K , control.kd\n0.10000000000000001,2\n\n3e-5, 4\n");
  const CaseTable t = read_case_table(good);
  REQUIRE(t.rows == 2);
  REQUIRE(t.columns == std::vector<std::string>{"control.K", "control.kd"});
  CHECK(t.at(0, 0) == 0.1);
  CHECK(t.at(1, 0) == 3e-5);
  CHECK(t.at(1, 1) == 4.0);
  CHECK(t.sha256 ==
        sha256_hex("# comment\ncontrol.K , control.kd\n0.10000000000000001,2\n\n3e-5, 4\n"));

  const auto err = [&](const std::string& text) {
    const std::string p = s.write("bad.csv", text);
    return error_of([&] { (void)read_case_table(p); });
  };
  CHECK_THAT(err("a,b\n1,x\n"),
             Catch::Contains("bad.csv: row 0 (line 2), column b: \"x\" is not a number"));
  CHECK_THAT(err("a,b\n1,2\n1,\n"), Catch::Contains("row 1 (line 3), column b: missing cell"));
  CHECK_THAT(err("a,b\n1\n"), Catch::Contains("row 0 (line 2), column b: missing cell"));
  CHECK_THAT(err("a,b\n1,2,3\n"), Catch::Contains("row 0 (line 2): has 3 cells"));
  CHECK_THAT(err("a,a\n1,2\n"), Catch::Contains("column a appears twice"));
  CHECK_THAT(err("a,b\n1,inf\n"), Catch::Contains("column b: inf is not a finite number"));
  CHECK_THAT(err("a,b\n"), Catch::Contains("holds no rows"));
  CHECK_THAT(error_of([&] { (void)read_case_table(s.file("none.csv")); }),
             Catch::Contains("cannot open the case table"));
}

TEST_CASE("case tables: an HDF5 table is one dataset per column", "[cases]") {
  Scratch s;
  const std::string path = s.file("t.h5");
  {
    const h5::Handle f = h5::create_file(path);
    const double k[3] = {11.0, 12.5, 0.1};
    const double kd[2] = {1.0, 2.0};
    h5::Handle a = h5::create_dataset(f.get(), "control.K", H5T_IEEE_F64LE, {3}, {});
    h5::write_rows(a.get(), H5T_NATIVE_DOUBLE, 0, 3, k);
    h5::Handle b = h5::create_dataset(f.get(), "control.kd", H5T_IEEE_F64LE, {2}, {});
    h5::write_rows(b.get(), H5T_NATIVE_DOUBLE, 0, 2, kd);
  }
  CHECK_THAT(error_of([&] { (void)read_case_table(path); }),
             Catch::Contains("t.h5: row 2, column control.kd: missing cell"));
  {
    const h5::Handle f = h5::create_file(path);
    const double k[3] = {11.0, 12.5, 0.1};
    h5::Handle a = h5::create_dataset(f.get(), "control.K", H5T_IEEE_F64LE, {3}, {});
    h5::write_rows(a.get(), H5T_NATIVE_DOUBLE, 0, 3, k);
  }
  const CaseTable t = read_case_table(path);
  REQUIRE(t.rows == 3);
  CHECK(t.at(2, 0) == 0.1);
}

TEST_CASE("case tables: the reader checks the table against the study", "[cases]") {
  Scratch s;
  const auto err = [&](const std::string& table, const std::string& extra = "") {
    return error_of([&] { (void)study_with(s, table, extra); });
  };
  CHECK_THAT(err("control.K,plant.inertai.x\n12,4\n"),
             Catch::Contains("cases.csv: header row, column plant.inertai.x: unknown key; did "
                             "you mean `plant.inertia.x`?"));
  CHECK_THAT(
      err("control.K\n12\n-1\n"),
      Catch::Contains("cases.csv: row 1, column control.K: -1 is out of range: must be > 0"));
  CHECK_THAT(err("plant.inertia.y\n5\n2e12\n"),
             Catch::Contains("row 1, column plant.inertia.y: 2000000000000 is out of range"));
  CHECK_THAT(err("actuator.torque_max\n1\n0\n"),
             Catch::Contains("row 1, column actuator.torque_max: 0 is out of range: must be > 0"));
  CHECK_THAT(err("actuator.torque_max_norm\n1\n"),
             Catch::Contains("column actuator.torque_max_norm: the study does not set"));
  CHECK_THAT(err("control.K_rel\n1\n"),
             Catch::Contains("column control.K_rel: the study does not set"));
  CHECK_THAT(err("plant.wheel_inertia.x\n1\n"), Catch::Contains("the plant is rigid"));
  CHECK_THAT(err("initial.attitude.q0,initial.attitude.q1\n1,0\n"),
             Catch::Contains("needs all four columns"));
  CHECK_THAT(err("plant.inertia.x,plant.inertia.y,plant.inertia.z\n1,4,6\n"),
             Catch::Contains("row 0, columns plant.inertia.x, .y, .z: [1, 4, 6] are no principal"));
  CHECK_THAT(err("control.K\n12\n13\n", "[study]\nsamples = 3\n"),
             Catch::Contains("cases.csv: has 2 rows, but study.samples = 3"));
  CHECK_THAT(err("control.K\n12\n", "[sweep]\nparameter = \"control.K\"\nvalues = [1.0, 2.0]\n"),
             Catch::Contains("column control.K: the study sweeps control.K"));
  const StudyConfig cfg = study_with(s, "control.K\n12\n13\n");
  CHECK(cfg.samples == 2);
  REQUIRE(cfg.cases);
  CHECK(cfg.cases->path == s.file("cases.csv"));
}

TEST_CASE("case tables: a row fixes its keys, every other key is drawn as without the table",
          "[cases]") {
  Scratch s;
  const StudyConfig with = study_with(
      s,
      "plant.inertia.x,control.K,initial.omega_rel.y,actuator.torque_max,disturbance.torque_body.z,"
      "initial.attitude.q0,initial.attitude.q1,initial.attitude.q2,initial.attitude.q3\n"
      "4.25,11.5,0.03125,0.75,-2e-4,1,0,0,0\n"
      "3.75,19.5,-0.0625,1.25,3e-4,0,1,0,0\n");
  const std::string plain_path = s.write("plain.toml", kStudy);
  const StudyConfig without = read_study_config(plain_path);
  for (std::uint64_t i = 0; i < 2; ++i) {
    INFO("row " << i);
    RunRecord a, b;
    (void)draw_sample(with, i, &a);
    (void)draw_sample(without, i, &b);
    const CaseTable& t = *with.cases;
    CHECK(a.inertia[0] == t.at(i, 0));
    CHECK(a.K == t.at(i, 1));
    CHECK(a.omega_rel0[1] == t.at(i, 2));
    CHECK(a.perturbation[12] == t.at(i, 3));  // actuator_torque_max, after the disturbance's 12
    CHECK(a.perturbation[2] == t.at(i, 4));   // disturbance_torque_body.z
    // Drawn as without the table: the other components, kd, the rest of the disturbance.
    CHECK(a.inertia[4] == b.inertia[4]);
    CHECK(a.omega_rel0[0] == b.omega_rel0[0]);
    CHECK(a.omega_rel0[2] == b.omega_rel0[2]);
    CHECK(a.kd == b.kd);
    CHECK(a.perturbation[1] == b.perturbation[1]);
    CHECK(b.perturbation[12] != t.at(i, 3));  // without the table the limit is drawn
    // The attitude: q = 1 is the target (α0 = n), q = i turns n = e3 into −e3.
    CHECK(a.alpha0[2] == (i == 0 ? 1.0 : -1.0));
  }
}
