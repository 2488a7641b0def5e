// OutputFile (io/output_file.hpp), the one way basin writes a file: what claim refuses, that the
// output's name holds only a whole file, that a temporary never survives a failure, and that a
// planted link is never followed. The commands that use it are tested whole by
// tests/reliability/writers*_test.sh; these run in the sanitizer stage too.
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "io/output_file.hpp"
#include "model/config.hpp"
#include "support/scratch.hpp"

namespace fs = std::filesystem;
using basin::ConfigError;
using basin::OutputFile;
using basin::OutputRules;
using basin::test::Scratch;

namespace {

std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void put(const std::string& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

// claim must throw a ConfigError whose message contains `fragment`.
void refused(const std::string& path, const OutputRules& rules, const std::string& fragment) {
  CAPTURE(path, fragment);
  try {
    (void)OutputFile::claim(path, rules);
    FAIL("claimed");
  } catch (const ConfigError& e) {
    CHECK(std::string(e.what()).find(fragment) != std::string::npos);
  }
}

bool exists_or_link(const std::string& p) {
  struct stat st {};
  return ::lstat(p.c_str(), &st) == 0;
}

}  // namespace

TEST_CASE("output_file: a written output appears whole under its name, and only at commit") {
  Scratch s("basin_output");
  const std::string out = s.file("out.txt");
  {
    OutputFile f = OutputFile::claim(out, OutputRules{});
    CHECK(fs::exists(out + ".lock"));
    f.open();
    f.write("first half, ");
    CHECK(!exists_or_link(out));  // nothing under the name before the commit
    CHECK(fs::exists(out + ".tmp"));
    f.write("second half\n");
    f.commit();
    CHECK(slurp(out) == "first half, second half\n");
    CHECK(!exists_or_link(out + ".tmp"));
  }
  CHECK(!exists_or_link(out + ".lock"));  // the lock goes with the OutputFile
}

TEST_CASE("output_file: an uncommitted temporary is removed, and the old file stays") {
  Scratch s("basin_output");
  const std::string out = s.file("out.txt");
  put(out, "old");
  OutputRules r;
  r.overwrite = true;
  {
    OutputFile f = OutputFile::claim(out, r);
    f.open();
    f.write("new but never committed");
  }  // an exception, a failed write: the destructor
  CHECK(slurp(out) == "old");
  CHECK(!exists_or_link(out + ".tmp"));
  {
    OutputFile f = OutputFile::claim(out, r);
    (void)f.reserve();  // for a library that creates the file itself
    put(out + ".tmp", "written by the library");
    f.discard();
  }
  CHECK(!exists_or_link(out + ".tmp"));
  // remove_uncommitted_temporaries (what a signal handler calls) removes a live one.
  OutputFile f = OutputFile::claim(out, r);
  f.open();
  CHECK(fs::exists(out + ".tmp"));
  basin::remove_uncommitted_temporaries();
  CHECK(!exists_or_link(out + ".tmp"));
}

TEST_CASE("output_file: a stop request before the commit writes nothing") {
  Scratch s("basin_output");
  const std::string out = s.file("out.txt");
  std::atomic<bool> stop{false};
  OutputRules r;
  r.stop = &stop;
  OutputFile f = OutputFile::claim(out, r);
  f.open();
  f.write("complete, but the user pressed Ctrl-C");
  stop = true;
  CHECK_THROWS_AS(f.commit(), basin::Interrupted);
  CHECK(!exists_or_link(out));
  CHECK(!exists_or_link(out + ".tmp"));
}

TEST_CASE("output_file: a link planted at the temporary's name is removed, never followed") {
  Scratch s("basin_output");
  const std::string out = s.file("out.txt");
  const std::string victim = s.file("victim");
  put(victim, "precious");
  fs::create_symlink(victim, out + ".tmp");
  {
    OutputFile f = OutputFile::claim(out, OutputRules{});
    f.open();
    f.write("the output");
    f.commit();
  }
  CHECK(slurp(victim) == "precious");
  CHECK(slurp(out) == "the output");
  CHECK(!fs::is_symlink(fs::symlink_status(out)));
  // A dangling one: its target is never created.
  fs::create_symlink(s.file("nowhere"), s.file("o2.txt.tmp"));
  {
    OutputFile f = OutputFile::claim(s.file("o2.txt"), OutputRules{});
    f.open();
    f.commit();
  }
  CHECK(!exists_or_link(s.file("nowhere")));
}

TEST_CASE("output_file: claim refuses the command's inputs, through symbolic and hard links") {
  Scratch s("basin_output");
  const std::string in = s.file("study.toml");
  put(in, "[study]\n");
  OutputRules r;
  r.overwrite = true;
  r.inputs = {in};
  refused(in, r, "is an input of this command");
  fs::create_symlink(in, s.file("soft.toml"));
  refused(s.file("soft.toml"), r, "is the same file as");
  fs::create_hard_link(in, s.file("hard.toml"));
  refused(s.file("hard.toml"), r, "is the same file as");
  // A name basin writes beside the output is checked too: OUT.tmp must not be the input.
  fs::create_symlink(in, s.file("x.h5.tmp"));
  refused(s.file("x.h5"), r, "is the same file as");
  r.beside = {".partial"};
  fs::create_hard_link(in, s.file("y.h5.partial"));
  refused(s.file("y.h5"), r, "is the same file as");
  CHECK(slurp(in) == "[study]\n");
}

TEST_CASE("output_file: claim refuses what is no regular file, also with overwrite") {
  Scratch s("basin_output");
  OutputRules r;
  r.overwrite = true;
  fs::create_directory(s.file("dir"));
  refused(s.file("dir"), r, "is a directory");
  refused(s.file("dir") + "/", r, "names a directory");
  REQUIRE(::mkfifo(s.file("fifo").c_str(), 0644) == 0);
  refused(s.file("fifo"), r, "is a FIFO");
  const int sock = ::socket(AF_UNIX, SOCK_STREAM, 0);
  REQUIRE(sock >= 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const std::string sp = s.file("sock");
  REQUIRE(sp.size() < sizeof addr.sun_path);
  std::copy(sp.begin(), sp.end(), addr.sun_path);
  REQUIRE(::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
  refused(sp, r, "is a socket");
  ::close(sock);
  fs::create_symlink(s.file("dir"), s.file("to_dir"));
  refused(s.file("to_dir"), r, "is a link to a directory");
  // A directory at the temporary's name cannot be removed: refused, not followed into.
  fs::create_directory(s.file("t.h5.tmp"));
  refused(s.file("t.h5"), r, "basin needs this name");
  CHECK(fs::is_directory(s.file("t.h5.tmp")));
}

TEST_CASE("output_file: claim refuses an existing file, a missing directory, empty and -") {
  Scratch s("basin_output");
  const std::string out = s.file("exists.txt");
  put(out, "old");
  refused(out, OutputRules{}, "output file exists; pass --overwrite");
  CHECK(slurp(out) == "old");
  CHECK(!exists_or_link(out + ".lock"));  // the refusal gave the lock back
  refused(s.file("no/such/dir/out.h5"), OutputRules{}, "does not exist");
  CHECK(!fs::exists(s.file("no")));
  refused("", OutputRules{}, "names no file");
  refused("-", OutputRules{}, "to stdout");
  OutputRules to_stdout;
  to_stdout.allow_stdout = true;
  OutputFile f = OutputFile::claim("-", to_stdout);
  CHECK(f.to_stdout());
  CHECK(f.open() == 1);
  // A default output may create its directory.
  OutputRules made;
  made.create_parent = true;
  OutputFile g = OutputFile::claim(s.file("results/x.h5"), made);
  CHECK(fs::is_directory(s.file("results")));
}

TEST_CASE("output_file: one writer per output") {
  Scratch s("basin_output");
  const std::string out = s.file("out.txt");
  OutputFile a = OutputFile::claim(out, OutputRules{});
  refused(out, OutputRules{}, "another basin process is writing this output");
}

TEST_CASE("output_file: a file-size limit is an error naming the output, and leaves nothing") {
  // As under `ulimit -f 0`, with SIGXFSZ ignored as basin's main() ignores it: write(2) fails
  // with EFBIG, which must surface as an error with the system's reason.
  Scratch s("basin_output");
  const std::string out = s.file("out.txt");
  OutputFile f = OutputFile::claim(out, OutputRules{});
  f.open();
  rlimit saved{};
  REQUIRE(::getrlimit(RLIMIT_FSIZE, &saved) == 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit zero = saved;
  zero.rlim_cur = 0;
  REQUIRE(::setrlimit(RLIMIT_FSIZE, &zero) == 0);
  std::string message;
  try {
    f.write("more than zero bytes");
  } catch (const std::runtime_error& e) {
    message = e.what();
  }
  ::setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, old_handler);
  CHECK(message.find(out) != std::string::npos);
  CHECK(message.find("File too large") != std::string::npos);
  f.discard();
  CHECK(!exists_or_link(out));
  CHECK(!exists_or_link(out + ".tmp"));
}
