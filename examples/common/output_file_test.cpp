// The tools' output rule (output_file.hpp) on every kind of path it names: a regular file
// (mode kept), a symlink (target replaced, link kept), a FIFO and /dev/null (written in place,
// never replaced), /dev/full and a missing directory (errors, no temporary left), a directory
// (refused), equal paths (refused by option), a failed stdout, and a signal during a write.
#include <catch2/catch.hpp>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <future>
#include <iterator>
#include <sstream>
#include <streambuf>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "output_file.hpp"

using namespace magctl::tools;
namespace fs = std::filesystem;

namespace {

/// A fresh scratch directory per test case.
fs::path scratch(const std::string& name) {
  const fs::path d = fs::current_path() / "output_file_test_work" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Names in `dir` that look like a temporary of ours.
std::vector<std::string> temporaries(const fs::path& dir) {
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp.") != std::string::npos) found.push_back(e.path().string());
  return found;
}

struct stat stat_of(const std::string& p) {
  struct stat st{};
  REQUIRE(::stat(p.c_str(), &st) == 0);
  return st;
}

}  // namespace

TEST_CASE("output file: a new file is created with 0666 & ~umask") {
  const fs::path d = scratch("new");
  const mode_t old = ::umask(022);
  const auto err = write_output_file((d / "a.csv").string(), "t,u\n1,2\n");
  ::umask(old);
  REQUIRE_FALSE(err);
  CHECK(slurp(d / "a.csv") == "t,u\n1,2\n");
  CHECK((stat_of((d / "a.csv").string()).st_mode & 07777) == 0644);
  CHECK(temporaries(d).empty());
}

TEST_CASE("output file: a regular file is replaced (a new inode) and keeps its mode") {
  const fs::path d = scratch("regular");
  const std::string p = (d / "out.csv").string();
  std::ofstream(p) << "old contents, longer than the new ones\n";
  REQUIRE(::chmod(p.c_str(), 0600) == 0);
  const ino_t before = stat_of(p).st_ino;
  std::ifstream reader(p);  // a reader of the old file still reads it whole
  REQUIRE_FALSE(write_output_file(p, "new\n"));
  CHECK(slurp(p) == "new\n");
  CHECK((stat_of(p).st_mode & 07777) == 0600);
  CHECK(stat_of(p).st_ino != before);
  std::string old_line;
  std::getline(reader, old_line);
  CHECK(old_line == "old contents, longer than the new ones");
  CHECK(temporaries(d).empty());
}

TEST_CASE("output file: a symlink's target is replaced, the link stays") {
  const fs::path d = scratch("symlink");
  fs::create_directories(d / "real");
  std::ofstream(d / "real" / "target.csv") << "old\n";
  REQUIRE(::chmod((d / "real" / "target.csv").c_str(), 0640) == 0);
  fs::create_symlink("real/target.csv", d / "link.csv");  // relative, resolved from the link's directory
  REQUIRE_FALSE(write_output_file((d / "link.csv").string(), "new\n"));
  CHECK(fs::is_symlink(d / "link.csv"));
  CHECK(fs::read_symlink(d / "link.csv") == "real/target.csv");
  CHECK(slurp(d / "real" / "target.csv") == "new\n");
  CHECK((stat_of((d / "real" / "target.csv").string()).st_mode & 07777) == 0640);
  CHECK(temporaries(d).empty());
  CHECK(temporaries(d / "real").empty());

  SECTION("a dangling link: its target is created beside the target's name") {
    fs::create_symlink("real/later.csv", d / "dangling.csv");
    REQUIRE_FALSE(write_output_file((d / "dangling.csv").string(), "x\n"));
    CHECK(fs::is_symlink(d / "dangling.csv"));
    CHECK(slurp(d / "real" / "later.csv") == "x\n");
  }
}

TEST_CASE("output file: a FIFO is written in place, not replaced") {
  const fs::path d = scratch("fifo");
  const std::string p = (d / "pipe").string();
  REQUIRE(::mkfifo(p.c_str(), 0600) == 0);
  auto reader = std::async(std::launch::async, [p] {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  });
  REQUIRE_FALSE(write_output_file(p, "through the pipe\n"));
  REQUIRE(reader.wait_for(std::chrono::seconds(10)) == std::future_status::ready);
  CHECK(reader.get() == "through the pipe\n");
  CHECK(S_ISFIFO(stat_of(p).st_mode));
  CHECK(temporaries(d).empty());
}

TEST_CASE("output file: /dev/null is written in place and stays a device") {
  const struct stat before = stat_of("/dev/null");
  REQUIRE_FALSE(write_output_file("/dev/null", "discarded\n"));
  const struct stat after = stat_of("/dev/null");
  CHECK(S_ISCHR(after.st_mode));
  CHECK(after.st_ino == before.st_ino);
  CHECK(after.st_rdev == before.st_rdev);
  CHECK(temporaries("/dev").empty());
  // The staged form (what gnuplot writes by name) copies into the device, too.
  OutputFile f;
  REQUIRE_FALSE(f.stage("/dev/null"));
  CHECK(f.temp_path().rfind("/dev/", 0) != 0);
  std::ofstream(f.temp_path(), std::ios::binary) << "png bytes";
  REQUIRE_FALSE(f.commit());
  CHECK(S_ISCHR(stat_of("/dev/null").st_mode));
}

TEST_CASE("output file: /dev/full is an error naming the path and the reason") {
  const auto err = write_output_file("/dev/full", std::string(100000, 'x'));
  REQUIRE(err);
  CHECK(err->find("/dev/full") != std::string::npos);
  CHECK(err->find(std::strerror(ENOSPC)) != std::string::npos);
  CHECK(S_ISCHR(stat_of("/dev/full").st_mode));
}

TEST_CASE("output file: a directory is refused, a missing directory is an error, nothing is left") {
  const fs::path d = scratch("refused");
  const auto dir_err = write_output_file(d.string(), "x");
  REQUIRE(dir_err);
  CHECK(dir_err->find(std::strerror(EISDIR)) != std::string::npos);
  CHECK(fs::is_directory(d));
  CHECK(check_output_path(d.string()));

  const std::string missing = (d / "no-such-dir" / "out.csv").string();
  const auto missing_err = write_output_file(missing, "x");
  REQUIRE(missing_err);
  CHECK(missing_err->find(missing) != std::string::npos);
  CHECK(missing_err->find(std::strerror(ENOENT)) != std::string::npos);
  CHECK(check_output_path(missing));
  CHECK_FALSE(fs::exists(d / "no-such-dir"));
  CHECK(temporaries(d).empty());
  CHECK_FALSE(check_output_path((d / "fine.csv").string()));
}

TEST_CASE("output file: an abandoned or failed write leaves the old file and no temporary") {
  const fs::path d = scratch("failed");
  const std::string p = (d / "keep.csv").string();
  std::ofstream(p) << "old\n";
  {
    OutputFile f;
    REQUIRE_FALSE(f.open(p));
    REQUIRE_FALSE(f.write("partial"));
    CHECK(temporaries(d).size() == 1);
  }  // never committed: as after any error
  CHECK(slurp(p) == "old\n");
  CHECK(temporaries(d).empty());

  // A rename that fails (the name became a non-empty directory meanwhile): error, no temporary.
  const std::string q = (d / "becomes-dir").string();
  OutputFile f;
  REQUIRE_FALSE(f.open(q));
  REQUIRE_FALSE(f.write("data"));
  fs::create_directories(d / "becomes-dir" / "inside");
  const auto err = f.commit();
  REQUIRE(err);
  CHECK(err->find(q) != std::string::npos);
  CHECK(temporaries(d).empty());
}

TEST_CASE("output file: two outputs naming one file, or an output naming an input, are refused") {
  const fs::path d = scratch("distinct");
  const std::string x = (d / "x.csv").string();
  const std::string in = (d / "in.json").string();
  std::ofstream(in) << "{}";
  const std::vector<NamedPath> inputs{{"--scenario", in}};

  SECTION("the same name, not yet existing") {
    const std::vector<NamedPath> outs{{"--trace", x}, {"--plot", x}};
    const auto e = check_distinct_paths(inputs, outs);
    REQUIRE(e);
    CHECK(*e == "--trace and --plot name the same file " + x);
  }
  SECTION("two spellings of one new file") {
    const std::vector<NamedPath> outs{{"--trace", x}, {"--plot", (d / "sub" / ".." / "x.csv").string()}};
    fs::create_directories(d / "sub");
    const auto e = check_distinct_paths(inputs, outs);
    REQUIRE(e);
    CHECK(e->find("--trace") != std::string::npos);
    CHECK(e->find("--plot") != std::string::npos);
  }
  SECTION("an output that is the input, through a symlink") {
    fs::create_symlink(in, d / "alias.json");
    const std::vector<NamedPath> outs{{"--trace", (d / "alias.json").string()}};
    const auto e = check_distinct_paths(inputs, outs);
    REQUIRE(e);
    CHECK(e->find("--trace") != std::string::npos);
    CHECK(e->find("--scenario") != std::string::npos);
  }
  SECTION("distinct files, and options not given") {
    const std::vector<NamedPath> outs{{"--trace", x}, {"--plot", (d / "y.png").string()}, {"--json", ""}};
    CHECK_FALSE(check_distinct_paths(inputs, outs));
  }
}

namespace {
/// A stream buffer that refuses every byte (a full disk behind stdout).
struct FullBuffer : std::streambuf {
  int_type overflow(int_type) override { return traits_type::eof(); }
  std::streamsize xsputn(const char*, std::streamsize) override { return 0; }
};
}  // namespace

TEST_CASE("output file: flush_ok reports a stream that failed") {
  std::ostringstream fine;
  fine << "ok\n";
  CHECK(flush_ok(fine));
  FullBuffer full;
  std::ostream out(&full);
  out << "lost\n";
  CHECK_FALSE(flush_ok(out));
}

TEST_CASE("output file: a signal during a write removes the temporary and kills by that signal") {
  const fs::path d = scratch("signal");
  const std::string p = (d / "big.csv").string();
  std::ofstream(p) << "old\n";
  int ready[2];
  REQUIRE(::pipe(ready) == 0);
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::close(ready[0]);
    std::signal(SIGTERM, SIG_DFL);  // Catch2's own handler off: the program's default
    OutputFile f;
    if (f.open(p) || f.write("half a record")) ::_exit(3);
    const char one = 1;
    if (::write(ready[1], &one, 1) != 1) ::_exit(4);
    ::pause();  // SIGTERM arrives here, mid-write
    ::_exit(5);
  }
  ::close(ready[1]);
  char got = 0;
  REQUIRE(::read(ready[0], &got, 1) == 1);
  ::close(ready[0]);
  CHECK(temporaries(d).size() == 1);
  REQUIRE(::kill(child, SIGTERM) == 0);
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  CHECK(WIFSIGNALED(status));
  if (WIFSIGNALED(status)) CHECK(WTERMSIG(status) == SIGTERM);
  CHECK(temporaries(d).empty());
  CHECK(slurp(p) == "old\n");
}
