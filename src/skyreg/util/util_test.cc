#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

TEST(ParseDouble, AcceptsWholeNumbersOnly) {
  EXPECT_DOUBLE_EQ(ParseDouble("  12.5 ", "x"), 12.5);
  EXPECT_DOUBLE_EQ(ParseDouble("+3e2", "x"), 300.0);
  EXPECT_DOUBLE_EQ(ParseDouble("-0.25", "x"), -0.25);
  EXPECT_THROW(ParseDouble("12.5abc", "x"), InputError);
  EXPECT_THROW(ParseDouble("", "x"), InputError);
  EXPECT_THROW(ParseDouble("nan", "x"), InputError);
}

TEST(ParseDouble, MessageNamesTheField) {
  try {
    ParseDouble("oops", "hip_main.dat:7 RAdeg");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("hip_main.dat:7 RAdeg"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("oops"), std::string::npos);
  }
}

TEST(ParseInt, RejectsFractions) {
  EXPECT_EQ(ParseInt(" 42", "x"), 42);
  EXPECT_THROW(ParseInt("4.2", "x"), InputError);
}

TEST(ParseDoubleList, CountIsEnforced) {
  auto v = ParseDoubleList("116.4075,39.904,50", 3, "--site");
  ASSERT_EQ(v.size(), 3u);
  EXPECT_DOUBLE_EQ(v[1], 39.904);
  EXPECT_THROW(ParseDoubleList("1,2", 3, "--site"), InputError);
  EXPECT_THROW(ParseDoubleList("1,,3", 3, "--site"), InputError);
}

TEST(WrapAngles, Ranges) {
  EXPECT_NEAR(WrapTwoPi(-0.5 * kPi), 1.5 * kPi, 1e-15);
  EXPECT_NEAR(WrapTwoPi(5 * kPi), kPi, 1e-12);
  EXPECT_NEAR(WrapPi(1.5 * kPi), -0.5 * kPi, 1e-12);
  EXPECT_GE(WrapTwoPi(-1e-18), 0.0);
  EXPECT_LT(WrapTwoPi(-1e-18), kTwoPi);
}

TEST(Checks, ThrowTheRightKind) {
  EXPECT_THROW(SKYREG_REQUIRE(false, "bad " << 1), InputError);
  EXPECT_THROW(SKYREG_CHECK(1 == 2, "bug"), InternalError);
}

namespace fs = std::filesystem;

// A fresh directory per test (removed at the end).
struct ScratchDir {
  fs::path path = fs::temp_directory_path() / ("skyreg-util-test-" + std::to_string(::getpid()));
  ScratchDir() {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~ScratchDir() { fs::remove_all(path); }
  std::vector<std::string> Names() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(path)) names.push_back(e.path().filename());
    std::sort(names.begin(), names.end());
    return names;
  }
};

TEST(OutputFile, NamesArePlainPaths) {
  ScratchDir dir;
  // cfitsio would read these as an HDU selector, a clobber flag and a template.
  for (const char* name : {"img[1].fits", "!x.wcs", "f(template)"}) {
    WriteFileAtomically(dir.path / name, "data");
    EXPECT_EQ(ReadFileToString(dir.path / name), "data") << name;
  }
  EXPECT_EQ(dir.Names(), (std::vector<std::string>{"!x.wcs", "f(template)", "img[1].fits"}))
      << "no temporary file may be left behind";
}

TEST(OutputFile, RefusesADirectoryAndKeepsIt) {
  ScratchDir dir;
  fs::create_directories(dir.path / "out");
  try {
    WriteFileAtomically(dir.path / "out", "data");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(dir.path / "out"));
  EXPECT_THROW(WriteFileAtomically(dir.path / "new/", "x"), InputError);
  EXPECT_THROW(WriteFileAtomically(dir.path / "missing" / "x", "x"), InputError);
  WriteFileAtomically("/dev/null", "x");  // a character device: written as a stream
  EXPECT_TRUE(IsStreamOutput("/dev/null"));
  EXPECT_THROW(ReadFileToString(dir.path / "out"), InputError);
}

TEST(OutputFile, UncommittedLeavesTheTargetAsItWas) {
  ScratchDir dir;
  WriteFileAtomically(dir.path / "a.json", "old");
  {
    OutputFile output(dir.path / "a.json");
    std::ofstream(output.temporary()) << "half";
    // destroyed without Commit(): a failed writer
  }
  EXPECT_EQ(ReadFileToString(dir.path / "a.json"), "old");
  EXPECT_EQ(dir.Names(), (std::vector<std::string>{"a.json"}));
}

TEST(OutputFile, FollowsASymbolicLink) {
  ScratchDir dir;
  WriteFileAtomically(dir.path / "real.json", "old");
  fs::create_symlink("real.json", dir.path / "link.json");
  WriteFileAtomically(dir.path / "link.json", "new");
  EXPECT_TRUE(fs::is_symlink(dir.path / "link.json"));
  EXPECT_EQ(ReadFileToString(dir.path / "real.json"), "new");
}


TEST(OutputFile, AnOutputThatIsAnInputIsRefused) {
  ScratchDir dir;
  ClearFileRoles();
  WriteFileAtomically(dir.path / "img.fits", "pixels");
  fs::create_symlink("img.fits", dir.path / "link.wcs");
  fs::create_hard_link(dir.path / "img.fits", dir.path / "hard.json");
  RegisterInputFile(dir.path / "img.fits", "image");
  for (const char* name : {"img.fits", "link.wcs", "hard.json"}) {
    try {
      RegisterOutputFile(dir.path / name, "--json");
      FAIL() << name << ": no exception";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("same file as the image"), std::string::npos) << e.what();
    }
    EXPECT_THROW(WriteFileAtomically(dir.path / name, "json"), InputError) << name;
  }
  EXPECT_EQ(ReadFileToString(dir.path / "img.fits"), "pixels");
  // The other order: an output registered first, then an input that is the same file.
  ClearFileRoles();
  RegisterOutputFile(dir.path / "link.wcs", "--wcs");
  EXPECT_THROW(RegisterInputFile(dir.path / "img.fits", "image"), InputError);
  ClearFileRoles();
  WriteFileAtomically(dir.path / "hard.json", "fine once no input is registered");
}

TEST(OutputFile, TwoOutputsOfOneCommandMayNotShareAFile) {
  ScratchDir dir;
  ClearFileRoles();
  RegisterOutputFile(dir.path / "a.json", "--json");
  RegisterOutputFile(dir.path / "a.json", "--json");  // the same option again: fine
  EXPECT_THROW(RegisterOutputFile(dir.path / "." / "a.json", "--wcs"), InputError);  // not there yet
  WriteFileAtomically(dir.path / "b.json", "x");
  fs::create_symlink("b.json", dir.path / "c.json");
  RegisterOutputFile(dir.path / "b.json", "--json2");
  EXPECT_THROW(RegisterOutputFile(dir.path / "c.json", "--overlay"), InputError);
  RegisterOutputFile("/dev/stdout", "--a");  // streams are exempt
  RegisterOutputFile("/dev/stdout", "--b");
  ClearFileRoles();
}

// A library call's own roles (Python's stack and calibrate_night): the same rules as the
// command's, without touching the command's set or another call's.
TEST(OutputFile, ALibraryCallsOwnRolesRefuseAnInputAndStayItsOwn) {
  ScratchDir dir;
  ClearFileRoles();
  WriteFileAtomically(dir.path / "img.fits", "pixels");
  fs::create_directory(dir.path / "out");
  fs::create_symlink("../img.fits", dir.path / "out" / "a.wcs");
  FileRoles call;
  call.AddInput(dir.path / "img.fits", "image of frame a");
  try {
    call.AddOutputsIn(dir.path / "out", {"night.json", "a.wcs"}, "out");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("out/a.wcs"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("same file as the image of frame a"), std::string::npos) << e.what();
  }
  EXPECT_EQ(ReadFileToString(dir.path / "img.fits"), "pixels");
  // Neither the command's roles nor a second call's know the first call's input.
  WriteFileAtomically(dir.path / "other.json", "x");
  RegisterOutputFile(dir.path / "img.fits", "--json");
  ClearFileRoles();
  FileRoles second;
  second.AddOutput(dir.path / "img.fits", "out");
  // An output folder that is a file, and one that is made when missing.
  EXPECT_THROW(second.AddOutputsIn(dir.path / "img.fits", {"x.json"}, "out"), InputError);
  second.AddOutputsIn(dir.path / "made" / "deeper", {"x.json"}, "out");
  EXPECT_TRUE(fs::is_directory(dir.path / "made" / "deeper"));
  // An input added after an output that is the same file is refused too.
  EXPECT_THROW(second.AddInput(dir.path / "img.fits", "image"), InputError);
}

// `--json /dev/stdout >> log`: the bytes go to the open descriptor (append), the log stays.
TEST(OutputFile, DescriptorNamesAreWrittenAsStreams) {
  ScratchDir dir;
  const fs::path log = dir.path / "log";
  WriteFileAtomically(log, "first line\n");
  const int fd = ::open(log.c_str(), O_WRONLY | O_APPEND);
  ASSERT_GE(fd, 0);
  const std::string name = "/proc/self/fd/" + std::to_string(fd);
  EXPECT_TRUE(IsStreamOutput(name));
  WriteFileAtomically(name, "second\n");
  WriteFileAtomically("/dev/fd/" + std::to_string(fd), "third\n");
  ::close(fd);
  EXPECT_EQ(ReadFileToString(log), "first line\nsecond\nthird\n");
  EXPECT_FALSE(fs::is_symlink(log));
  EXPECT_EQ(dir.Names(), (std::vector<std::string>{"log"}));
  // A FIFO is opened and written, not replaced.
  const fs::path fifo = dir.path / "pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const int reader = ::open(fifo.c_str(), O_RDONLY | O_NONBLOCK);
  ASSERT_GE(reader, 0);
  WriteFileAtomically(fifo, "through the pipe");
  char buffer[64] = {};
  EXPECT_EQ(::read(reader, buffer, sizeof(buffer) - 1), 16);
  ::close(reader);
  EXPECT_EQ(std::string(buffer), "through the pipe");
  EXPECT_EQ(fs::status(fifo).type(), fs::file_type::fifo);
  EXPECT_THROW(WriteFileAtomically("/dev/fd/987", "x"), InputError);  // not open
}

}  // namespace
}  // namespace skyreg
