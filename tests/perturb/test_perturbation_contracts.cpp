// The extension contract of a perturbation (docs/ARCHITECTURE.md, "Add a perturbation"),
// checked generically over every kind, with each omission planted once to show the check
// catches it: a kind declared but not registered, a recorded field written but not declared, a
// declared field never written, a write of the wrong width, and a stream id shared by two
// kinds. (The stream table itself refuses a duplicate id at compile time: sampling/rng.hpp.)
#include <cxxabi.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <memory>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <typeinfo>
#include <vector>

#include "model/record.hpp"
#include "perturb/registry.hpp"

using namespace basin;
namespace fs = std::filesystem;

namespace {

// The classes `class X final : public PerturbationKind` declared in the headers of `dir`.
std::set<std::string> declared_kinds(const fs::path& dir) {
  std::set<std::string> out;
  const std::regex decl(R"(class\s+(\w+)\s+(?:final\s+)?:\s*public\s+PerturbationKind\b)");
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".hpp") continue;
    std::ifstream in(e.path());
    std::stringstream text;
    text << in.rdbuf();
    const std::string s = text.str();
    for (std::sregex_iterator it(s.begin(), s.end(), decl), end; it != end; ++it)
      out.insert((*it)[1]);
  }
  return out;
}

std::string class_name(const PerturbationKind& k) {
  int status = 0;
  char* d = abi::__cxa_demangle(typeid(k).name(), nullptr, nullptr, &status);
  std::string name = status == 0 ? d : typeid(k).name();
  std::free(d);
  return name.substr(name.rfind(':') + 1);
}

std::set<std::string> registered_kinds() {
  std::set<std::string> out;
  for (const PerturbationKind* k : perturbation_kinds()) out.insert(class_name(*k));
  return out;
}

// The kinds' streams that are shared or not in the stream table.
std::vector<std::string> stream_problems(const std::vector<const PerturbationKind*>& kinds) {
  std::vector<std::string> out;
  std::set<Stream> seen;
  for (const PerturbationKind* k : kinds)
    for (const Stream s : k->streams()) {
      if (std::find(std::begin(kStreams), std::end(kStreams), s) == std::end(kStreams))
        out.push_back(std::string(k->section()) + ": a stream outside the Stream table");
      if (!seen.insert(s).second)
        out.push_back(std::string(k->section()) + ": a stream another kind uses");
    }
  return out;
}

// A study with every parameter of `kind` set to a literal inside its declared range.
StudyConfig activating(const PerturbationKind& kind) {
  StudyConfig cfg;
  for (const ParamDecl& d : kind.params()) {
    double v = 0.5;
    if (std::isfinite(d.min)) v = d.min + (d.min_open || d.min >= 0.0 ? 0.5 : 0.0);
    if (v > d.max) v = d.max;
    cfg.perturbation_params.push_back(
        {kind.key(d.key), VectorParam::literal_of(Vec3::Constant(v)), d.is_vector});
  }
  return cfg;
}

// A kind made wrong on purpose in one way.
class Planted final : public PerturbationKind {
 public:
  enum class Fault { none, undeclared, unwritten, wrong_width, twice };
  Planted(Fault f, Stream s = Stream::disturbance) : fault_(f), stream_(s) {}
  const char* section() const override { return "planted"; }
  std::vector<ParamDecl> params() const override {
    return {{"strength", false, "N*m", "a planted parameter"}};
  }
  Stream stream() const override { return stream_; }
  std::vector<RecordedField> recorded() const override {
    return {{"planted_strength", 1, "N*m", "the strength"}, {"planted_axis", 3, "", "an axis"}};
  }
  std::shared_ptr<const Perturbation> make(const KindInputs& /*in*/, std::uint64_t /*index*/,
                                           Rng* /*rng*/, RecordSlots* slots) const override {
    if (slots != nullptr) {
      slots->set("planted_strength", 1.0);
      switch (fault_) {
        case Fault::none:
          slots->set("planted_axis", Vec3::UnitX());
          break;
        case Fault::undeclared:
          slots->set("planted_axis", Vec3::UnitX());
          slots->set("planted_extra", 2.0);  // not in recorded()
          break;
        case Fault::unwritten:
          break;  // planted_axis never written
        case Fault::wrong_width:
          slots->set("planted_axis", 3.0);
          break;
        case Fault::twice:
          slots->set("planted_strength", 1.0);
          break;
      }
    }
    return nullptr;
  }

 private:
  Fault fault_;
  Stream stream_;
};

void make_into_slots(const PerturbationKind& k) {
  std::vector<double> slots(k.recorded_width(), 0.0);
  RecordSlots s(k.section(), k.recorded(), slots.data());
  (void)k.make(k.inputs(StudyConfig{}), 0, nullptr, &s);
  s.check_complete();
}

}  // namespace

TEST_CASE("perturbation contract: every kind declared in engine/perturb is registered",
          "[perturb][contract]") {
  const std::set<std::string> declared =
      declared_kinds(fs::path(BASIN_SOURCE_DIR) / "engine/perturb");
  REQUIRE(declared.size() >= 4);
  CHECK(declared == registered_kinds());
  // Planted: a header with a kind the registry does not list.
  const fs::path dir = fs::temp_directory_path() / "basin_planted_kind";
  fs::create_directories(dir);
  std::ofstream(dir / "magnetic.hpp") << "class MagneticKind final : public PerturbationKind {};\n";
  const std::set<std::string> with_planted = declared_kinds(dir);
  CHECK(with_planted.count("MagneticKind") == 1);
  CHECK(registered_kinds().count("MagneticKind") == 0);  // so the first check would fail
  fs::remove_all(dir);
}

TEST_CASE("perturbation contract: every kind writes each recorded field once, at its width",
          "[perturb][contract]") {
  for (const PerturbationKind* k : perturbation_kinds()) {
    INFO("kind " << k->section());
    const StudyConfig cfg = activating(*k);
    REQUIRE(k->active(cfg));
    std::vector<double> slots(kPerturbationSlots, 0.0);
    Rng rng(1, 0, static_cast<std::uint64_t>(k->stream()));
    RecordSlots s(k->section(), k->recorded(), slots.data());
    CHECK_NOTHROW(k->make(k->inputs(cfg), 0, &rng, &s));
    CHECK_NOTHROW(s.check_complete());
  }
}

TEST_CASE("perturbation contract: a kind's inputs hold its own parameters only",
          "[perturb][contract]") {
  // Every kind active at once: each kind's inputs name exactly its declared keys, set, and none
  // of another kind's (so make() cannot read them).
  StudyConfig all;
  for (const PerturbationKind* k : perturbation_kinds()) {
    const StudyConfig one = activating(*k);
    all.perturbation_params.insert(all.perturbation_params.end(), one.perturbation_params.begin(),
                                   one.perturbation_params.end());
  }
  all.seed = 77;
  all.omega0 = 0.5;
  for (const PerturbationKind* k : perturbation_kinds()) {
    INFO("kind " << k->section());
    const KindInputs in = k->inputs(all);
    CHECK(in.any());
    CHECK(in.seed == 77);
    CHECK(in.omega0 == 0.5);
    for (const ParamDecl& p : k->params()) CHECK(in.param(p.key) == all.find_param(k->key(p.key)));
    for (const PerturbationKind* other : perturbation_kinds()) {
      if (other == k) continue;
      for (const ParamDecl& p : other->params()) {
        const bool shared_name = [&] {
          for (const ParamDecl& q : k->params())
            if (std::string(q.key) == p.key) return true;
          return false;
        }();
        if (!shared_name) CHECK(in.param(p.key) == nullptr);
      }
    }
  }
}

TEST_CASE("perturbation contract: the planted omissions are caught", "[perturb][contract]") {
  CHECK_NOTHROW(make_into_slots(Planted(Planted::Fault::none)));
  CHECK_THROWS_WITH(make_into_slots(Planted(Planted::Fault::undeclared)),
                    Catch::Contains("does not declare"));
  CHECK_THROWS_WITH(make_into_slots(Planted(Planted::Fault::unwritten)),
                    Catch::Contains("never writes it"));
  CHECK_THROWS_WITH(make_into_slots(Planted(Planted::Fault::wrong_width)),
                    Catch::Contains("declares width 3"));
  CHECK_THROWS_WITH(make_into_slots(Planted(Planted::Fault::twice)),
                    Catch::Contains("written twice"));
}

TEST_CASE("perturbation contract: every kind's streams are its own and in the stream table",
          "[perturb][contract]") {
  CHECK(stream_problems(perturbation_kinds()).empty());
  // Planted: a second kind on the disturbance's stream.
  std::vector<const PerturbationKind*> kinds = perturbation_kinds();
  const Planted reuse(Planted::Fault::none, Stream::disturbance);
  kinds.push_back(&reuse);
  const std::vector<std::string> problems = stream_problems(kinds);
  REQUIRE(problems.size() == 1);
  CHECK(problems.front().find("another kind") != std::string::npos);
}
