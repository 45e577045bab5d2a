// Tests of the peer runner with a stand-in `solve-field` on PATH (a shell script): the command
// line carries exactly the options set, a written .wcs means solved, a non-zero exit or a
// missing .wcs means not, and the wall limit kills a peer that hangs.
#include "eval/bench/peer.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::bench {
namespace {

namespace fs = std::filesystem;

class BenchPeerFakeSolveField : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("skyreg_peer_test_" + std::to_string(getpid()));
    fs::create_directories(dir_ / "bin");
    old_path_ = std::getenv("PATH") ? std::getenv("PATH") : "";
    setenv("PATH", ((dir_ / "bin").string() + ":" + old_path_).c_str(), 1);
    std::ofstream(dir_ / "image.fits") << "not read by the stand-in";
  }
  void TearDown() override {
    setenv("PATH", old_path_.c_str(), 1);
    fs::remove_all(dir_);
  }
  // mode: "solve" writes the file after --wcs, "fail" exits 1, "hang" sleeps 30 s.
  void Install(const std::string& mode) {
    const fs::path script = dir_ / "bin" / "solve-field";
    std::ofstream(script) << "#!/bin/sh\n"
                          << "echo \"$@\" > " << (dir_ / "args.txt").string() << "\n"
                          << "case " << mode << " in\n"
                          << "  solve) while [ $# -gt 0 ]; do if [ \"$1\" = --wcs ]; then echo WCS > \"$2\"; fi; shift; done; exit 0;;\n"
                          << "  fail) exit 1;;\n"
                          << "  hang) exec sleep 30;;\n"
                          << "esac\n";
    chmod(script.c_str(), 0755);
  }
  std::string Args() {
    std::ifstream in(dir_ / "args.txt");
    std::string s;
    std::getline(in, s);
    return s;
  }
  fs::path dir_;
  std::string old_path_;
};

TEST_F(BenchPeerFakeSolveField, SolvedWhenTheWcsIsWrittenAndOnlyTheGivenOptionsPassed) {
  Install("solve");
  SolveFieldOptions o;
  o.scale_low_arcsec = 10;
  o.scale_high_arcsec = 20;
  o.cpulimit_s = 7;
  const PeerRun run = RunSolveField(dir_ / "image.fits", dir_ / "out.wcs", dir_, o);
  EXPECT_TRUE(run.solved);
  EXPECT_FALSE(run.timed_out);
  EXPECT_EQ(run.wcs, dir_ / "out.wcs");
  const std::string args = Args();
  EXPECT_NE(args.find("--scale-units arcsecperpix --scale-low 10 --scale-high 20"), std::string::npos) << args;
  EXPECT_NE(args.find("--cpulimit 7"), std::string::npos) << args;
  EXPECT_EQ(args.find("--ra"), std::string::npos) << args;          // no position hint given
  EXPECT_EQ(args.find("--downsample"), std::string::npos) << args;  // not given: the default
  EXPECT_NE(args.find("--out image.astrometry"), std::string::npos) << args;
}

TEST_F(BenchPeerFakeSolveField, NotSolvedOnFailureAndKilledAtTheWallLimit) {
  Install("fail");
  std::ofstream(dir_ / "out.wcs") << "stale";  // a WCS left from an earlier run must not count
  PeerRun run = RunSolveField(dir_ / "image.fits", dir_ / "out.wcs", dir_, {});
  EXPECT_FALSE(run.solved);
  EXPECT_EQ(run.status, 1);
  EXPECT_FALSE(fs::exists(dir_ / "out.wcs"));
  Install("hang");
  SolveFieldOptions o;
  o.timeout_s = 0.5;
  run = RunSolveField(dir_ / "image.fits", dir_ / "out.wcs", dir_, o);
  EXPECT_FALSE(run.solved);
  EXPECT_TRUE(run.timed_out);
  EXPECT_EQ(run.status, 124);  // coreutils timeout's exit status on the limit
}

TEST(BenchPeer, ShellQuoteAndOptionChecks) {
  EXPECT_EQ(ShellQuote("/tmp/a_b-1.fits"), "/tmp/a_b-1.fits");
  EXPECT_EQ(ShellQuote("a b"), "'a b'");
  EXPECT_EQ(ShellQuote("it's"), "'it'\\''s'");
  int status = -1;
  RunTimedMs("exit 3", status);
  EXPECT_EQ(status, 3);
  SolveFieldOptions bad;
  bad.scale_low_arcsec = 5;
  bad.scale_high_arcsec = 1;
  EXPECT_THROW(bad.Check(), InputError);
}

}  // namespace
}  // namespace skyreg::bench
