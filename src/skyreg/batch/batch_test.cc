// Manifests, seed chains, shards and the JSON-lines file of batch/ (the solving itself is
// tested end to end by python/tests/test_batch.py against `skyreg solve`).
#include "skyreg/batch/batch.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <set>
#include <thread>

#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

namespace fs = std::filesystem;

class BatchTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("skyreg_batch_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path Write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  fs::path dir_;
};

TEST_F(BatchTest, ManifestReadsPathsAndObjectsRelativeToItsFolder) {
  const fs::path m = Write("m.txt",
                           "# night 1\n"
                           "a.fits\n"
                           "\n"
                           "  /abs/b.fits  \n"
                           "{\"image\": \"sub/c.fits\", \"camera\": \"east\", \"hints\": {\"focal_mm\": 50}, "
                           "\"mask\": \"east_mask.png\"}\n");
  const std::vector<BatchFrame> f = ReadManifest(m);
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[2].mask, (dir_ / "east_mask.png").string());
  EXPECT_TRUE(f[0].mask.empty());
  EXPECT_EQ(f[0].image, (dir_ / "a.fits").string());
  EXPECT_EQ(f[1].image, "/abs/b.fits");
  EXPECT_EQ(f[2].image, (dir_ / "sub/c.fits").string());
  EXPECT_EQ(f[2].camera, "east");
  EXPECT_EQ(f[2].hints["focal_mm"], 50);
  EXPECT_EQ(f[2].index, 2);
}

TEST_F(BatchTest, ManifestErrorsNameTheLine) {
  const fs::path m = Write("bad.txt", "a.fits\n{\"image\": \"b.fits\", \"hint\": {}}\n");
  try {
    ReadManifest(m);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt:2: unknown key \"hint\""), std::string::npos) << e.what();
  }
  const fs::path h = Write("badhint.txt", "{\"image\": \"b.fits\", \"hints\": {\"focal_mm\": \"fifty\"}}\n");
  EXPECT_THROW(ReadManifest(h), InputError);
  EXPECT_THROW(ReadManifest(Write("empty.txt", "# nothing\n")), InputError);
  EXPECT_THROW(ReadManifest(Write("badmask.txt", "{\"image\": \"b.fits\", \"mask\": 3}\n")), InputError);
}

std::vector<BatchFrame> Frames(const std::vector<std::string>& cameras) {
  std::vector<BatchFrame> frames;
  for (size_t i = 0; i < cameras.size(); ++i) {
    BatchFrame f;
    f.image = "/x/" + std::to_string(i) + ".fits";
    f.camera = cameras[i];
    f.index = static_cast<int>(i);
    frames.push_back(f);
  }
  return frames;
}

TEST_F(BatchTest, ChainsFollowEachCameraAndAreCutEveryChainLength) {
  std::vector<BatchFrame> f = Frames({"a", "b", "a", "a", "b", "a"});
  PlanChains(f, 2);
  // a: frames 0, 2 | 3, 5; b: frames 1, 4.
  EXPECT_EQ(f[0].seed_from, -1);
  EXPECT_EQ(f[2].seed_from, 0);
  EXPECT_EQ(f[2].chain, f[0].chain);
  EXPECT_EQ(f[3].seed_from, -1);
  EXPECT_NE(f[3].chain, f[0].chain);
  EXPECT_EQ(f[5].seed_from, 3);
  EXPECT_EQ(f[4].seed_from, 1);
  EXPECT_EQ(f[1].chain, f[4].chain);
}

TEST_F(BatchTest, ShardsTakeWholeChainsAndTogetherEveryFrameOnce) {
  std::vector<BatchFrame> f = Frames({"a", "a", "a", "b", "b", "a", "c"});
  PlanChains(f, 2);
  std::multiset<int> seen;
  for (int k = 1; k <= 3; ++k) {
    std::set<int> chains;
    for (const BatchFrame& x : SelectShard(f, k, 3)) {
      seen.insert(x.index);
      chains.insert(x.chain);
    }
    for (const BatchFrame& x : f) {
      // A chain is either wholly in the shard or not at all.
      if (chains.count(x.chain)) {
        EXPECT_EQ(x.chain % 3, k - 1);
      }
    }
  }
  EXPECT_EQ(seen.size(), f.size());
  for (const BatchFrame& x : f) EXPECT_EQ(seen.count(x.index), 1u);
  EXPECT_THROW(SelectShard(f, 4, 3), InputError);
}

TEST_F(BatchTest, WriterRemovesACutLastLineAndReaderSkipsIt) {
  const fs::path file = dir_ / "out" / "r.jsonl";
  {
    ResultsWriter w(file);
    w.Append({{"image", "/a"}, {"solved", true}});
    w.Append({{"image", "/b"}, {"solved", false}});
  }
  // A kill in the middle of a line.
  std::ofstream(file, std::ios::app) << "{\"image\": \"/c\", \"sol";
  EXPECT_EQ(ReadResults(dir_ / "out").size(), 2u);
  {
    ResultsWriter w(file);
    w.Append({{"image", "/c"}, {"solved", true}});
  }
  std::ifstream in(file);
  std::string l;
  int lines = 0;
  while (std::getline(in, l)) {
    ++lines;
    EXPECT_NO_THROW(nlohmann::json::parse(l)) << l;
  }
  EXPECT_EQ(lines, 3);
  const auto results = ReadResults(dir_ / "out");
  ASSERT_EQ(results.size(), 3u);
  EXPECT_TRUE(results.at("/c")["solved"].get<bool>());
}

TEST_F(BatchTest, ASecondWriterOnTheSameFileIsRefused) {
  const fs::path file = dir_ / "out" / "results.jsonl";
  {
    ResultsWriter first(file);
    first.Append({{"image", "/a"}});
    try {
      ResultsWriter second(file);  // a second run on the same --out
      FAIL() << "no exception";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("another skyreg batch"), std::string::npos) << e.what();
    }
    first.Append({{"image", "/b"}});
  }
  ResultsWriter rerun(file);  // sequential: resumes
  EXPECT_TRUE(rerun.warning().empty());
  EXPECT_EQ(ReadResults(dir_ / "out").size(), 2u);
}

TEST_F(BatchTest, ACutLineIsReportedAndResumeKeepsOnlyWhatItNeeds) {
  const fs::path file = dir_ / "out" / "results.jsonl";
  nlohmann::json big = {{"image", "/a"}, {"solved", true}, {"seed", {{"seeded", false}}},
                        {"time_ms", 5.0},
                        {"result", {{"attitude", {{"cam_from_icrs", {1, 0, 0, 0}}}},
                                    {"camera", {{"focal_mm", 50.0}}},
                                    {"hints", {{"pixel_um", 9.0}}},
                                    {"stars", nlohmann::json::array()}}}};
  for (int i = 0; i < 1000; ++i) big["result"]["stars"].push_back({{"u_px", i}, {"v_px", i}});
  {
    ResultsWriter w(file);
    w.Append(big);
  }
  std::ofstream(file, std::ios::app) << "{\"image\": \"/b\", \"sol";  // a full disk
  BatchFrame a, b;
  a.image = "/a";
  a.index = 0;
  a.chain = 0;
  b.image = "/b";
  b.index = 1;
  b.chain = 0;
  b.seed_from = 0;  // /b is to do, so /a's line is kept as its seed
  const auto state = ReadResumeState(dir_ / "out", {a, b});
  ASSERT_EQ(state.size(), 1u);
  const nlohmann::json& kept = state.at("/a");
  EXPECT_FALSE(kept["result"].contains("stars"));
  EXPECT_EQ(kept["result"]["camera"]["focal_mm"], 50.0);
  EXPECT_EQ(kept["result"]["hints"]["pixel_um"], 9.0);
  EXPECT_EQ(kept["seed"]["seeded"], false);
  EXPECT_LT(kept.dump().size(), 300u);
  ResultsWriter w(file);
  EXPECT_NE(w.warning().find("last line was cut"), std::string::npos) << w.warning();
  std::ifstream in(file);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.back(), '\n');
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1);
}

// Peak RSS growth of fn() run in a forked child, in kB (ru_maxrss at the end minus the resident
// size at the start of the child: a forked child's high-water mark starts at its resident size).
long ChildRssGrowthKb(const std::function<void()>& fn) {
  int fds[2];
  if (::pipe(fds) != 0) return -1;
  const pid_t pid = ::fork();
  if (pid == 0) {
    long pages = 0, resident = 0;
    if (FILE* f = std::fopen("/proc/self/statm", "r")) {
      if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
      std::fclose(f);
    }
    const long before_kb = resident * (::sysconf(_SC_PAGESIZE) / 1024);
    fn();
    struct rusage ru{};
    ::getrusage(RUSAGE_SELF, &ru);
    const long growth = ru.ru_maxrss - before_kb;
    if (::write(fds[1], &growth, sizeof growth) != sizeof growth) ::_exit(3);
    ::_exit(0);
  }
  ::close(fds[1]);
  long growth = -1;
  if (::read(fds[0], &growth, sizeof growth) != sizeof growth) growth = -1;
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? growth : -1;
}

TEST_F(BatchTest, AResumeOfALargeNightKeepsKeysAndSeedsOnly) {
  // Issue 25: a resume kept every line of every results file (2.7 GB for 30,000 frames), then a
  // few kB a frame. 2,000 frames of one camera in chains of 16, each line ~6 kB with a solve
  // document of the shapes a real one has (short arrays and objects that the old resume state
  // kept, 50 stars it dropped); the first 1,800 done but for 4 holes.
  constexpr int kFrames = 2000, kDone = 1800;
  const std::set<int> holes = {100, 517, 1300, 1555};
  BatchFrame one_camera;
  one_camera.camera = "c";
  std::vector<BatchFrame> frames(kFrames, one_camera);
  for (int i = 0; i < kFrames; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "/night/frame%05d.fits", i);
    frames[i].image = name;
    frames[i].index = i;
    frames[i].chain = i / 16;
    frames[i].seed_from = i % 16 ? i - 1 : -1;
  }
  auto line_of = [](const BatchFrame& f) {
    nlohmann::json camera = nlohmann::json::object();
    for (int k = 0; k < 20; ++k) {
      char key[8];
      std::snprintf(key, sizeof key, "p%d", k);
      camera[key] = 1000.0 + f.index + k / 7.0;
    }
    nlohmann::json matches = nlohmann::json::array();
    for (int k = 0; k < 30; ++k)
      matches.push_back({{"id", k}, {"u_px", k * 1.5}, {"v_px", k * 2.5}, {"mag", 5.0}, {"ok", true}});
    nlohmann::json stars = nlohmann::json::array();
    for (int k = 0; k < 50; ++k) stars.push_back({{"u_px", k + 0.25}, {"v_px", k + 0.5}, {"flux", 1e4}});
    return nlohmann::json{
        {"image", f.image}, {"solved", f.index % 7 != 0}, {"reason", f.index % 7 ? "solved" : "few stars"},
        {"summary", "x"}, {"camera", "c"}, {"index", f.index}, {"chain", f.chain},
        {"seed", {{"seeded", f.seed_from >= 0}}}, {"rms_residual_px", 0.1 + f.index * 1e-5},
        {"time_ms", 50.0},
        {"result", {{"attitude", {{"cam_from_icrs", {1.0, 0.0, 0.0, f.index * 1e-6}}}},
                    {"camera", camera}, {"matches_summary", matches}, {"stars", stars}}}};
  };
  fs::create_directories(dir_ / "out");
  {
    std::ofstream out(dir_ / "out" / "results.jsonl");
    for (int i = 0; i < kDone; ++i) {
      if (!holes.count(i)) out << line_of(frames[i]).dump() << "\n";
    }
  }
  ASSERT_GT(fs::file_size(dir_ / "out" / "results.jsonl"), 7u << 20);
  // The state, against what the test wrote: every done frame a key, a line only for the done
  // frames whose next frame is to do (the one before each hole, and frame 2699).
  const auto state = ReadResumeState(dir_ / "out", frames);
  EXPECT_EQ(state.size(), static_cast<size_t>(kDone - holes.size()));
  std::set<int> seeds;
  for (int i = 0; i < kFrames; ++i) {
    auto it = state.find(frames[i].image);
    const bool done = i < kDone && !holes.count(i);
    ASSERT_EQ(it != state.end(), done) << i;
    if (!done || it->second.is_null()) continue;
    seeds.insert(i);
    const nlohmann::json full = line_of(frames[i]);
    EXPECT_EQ(it->second["result"]["attitude"], full["result"]["attitude"]) << i;
    EXPECT_EQ(it->second["result"]["camera"], full["result"]["camera"]) << i;
    EXPECT_EQ(it->second["seed"], full["seed"]) << i;
    EXPECT_FALSE(it->second["result"].contains("stars")) << i;
  }
  EXPECT_EQ(seeds, (std::set<int>{99, 516, 1299, 1554, kDone - 1}));
  // The summary lines: one per done frame, in frame order, with what the table reads.
  const std::vector<nlohmann::json> summary = ReadSummaryLines(dir_ / "out", frames);
  ASSERT_EQ(summary.size(), state.size());
  EXPECT_EQ(summary[0], (nlohmann::json{{"solved", false}, {"reason", "few stars"},
                                        {"rms_residual_px", 0.1}, {"time_ms", 50.0},
                                        {"seed", {{"seeded", false}}}}));
  // Memory: the resume state and the summary lines stay a few MB (before: every line but its
  // star lists, the short arrays and objects above, was kept).
  const long state_kb = ChildRssGrowthKb([&] { ReadResumeState(dir_ / "out", frames); });
  const long summary_kb = ChildRssGrowthKb([&] { ReadSummaryLines(dir_ / "out", frames); });
  ASSERT_GE(state_kb, 0);
  ASSERT_GE(summary_kb, 0);
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "ASan keeps freed blocks in quarantine: RSS is not the live memory (state "
               << state_kb << " kB, summary " << summary_kb << " kB)";
#else
  EXPECT_LT(state_kb, 10 * 1024);
  EXPECT_LT(summary_kb, 10 * 1024);
  // The measurement sees memory: ReadResults (every whole line, Python's read_results) is far
  // above the bound on the same file.
  const long whole_kb = ChildRssGrowthKb([&] { ReadResults(dir_ / "out"); });
  EXPECT_GT(whole_kb, 10 * 1024);
  std::printf("RSS growth for %d done frames: resume state %ld kB, summary lines %ld kB, "
              "whole lines %ld kB\n",
              kDone - static_cast<int>(holes.size()), state_kb, summary_kb, whole_kb);
#endif
}

TEST_F(BatchTest, ANameThatIsNotUtf8IsWrittenLosslessly) {
  const fs::path file = dir_ / "out" / "results.jsonl";
  const std::string latin1 = "/night/caf\xe9.fits";
  {
    ResultsWriter w(file);
    w.Append({{"image", latin1}, {"solved", false}});  // nlohmann's dump() would throw
  }
  const auto results = ReadResults(dir_ / "out");
  ASSERT_EQ(results.count(latin1), 1u);  // keyed by the exact bytes: a rerun skips it
  EXPECT_EQ(results.at(latin1)["image_bytes_hex"], "2f6e696768742f636166e92e66697473");
  EXPECT_EQ(results.at(latin1)["image"], "/night/caf\xef\xbf\xbd.fits");  // U+FFFD
}

TEST_F(BatchTest, AnUnreadableFrameIsALineWithItsError) {
  BatchFrame f;
  f.image = (dir_ / "missing.fits").string();
  f.hints = nlohmann::json::object();
  const Catalog empty;
  const nlohmann::json line = SolveFrame(f, nullptr, BatchOptions{}, empty);
  EXPECT_FALSE(line["solved"].get<bool>());
  EXPECT_EQ(line["reason"], "error");
  EXPECT_NE(line["error"].get<std::string>().find("missing.fits"), std::string::npos) << line.dump();
}

TEST_F(BatchTest, AManifestMaskIsReadOncePerRun) {
  // A 4 x 3 mask, its left column masked: 3 of 12 pixels.
  Raster8 raster(4, 3, 1);
  for (int v = 0; v < 3; ++v) {
    for (int u = 1; u < 4; ++u) raster.data[v * 4 + u] = 255;
  }
  const fs::path png = dir_ / "mask.png";
  WritePng8(png, raster);
  SkyMaskCache masks;
  std::vector<std::shared_ptr<const SkyMask>> got(4);
  std::vector<std::thread> threads;
  for (size_t i = 0; i < got.size(); ++i) threads.emplace_back([&, i] { got[i] = masks.Get(png.string()); });
  for (std::thread& t : threads) t.join();
  ASSERT_TRUE(got[0]);
  EXPECT_EQ(got[0]->width, 4);
  EXPECT_EQ(got[0]->masked_px, 3);
  for (const auto& m : got) EXPECT_EQ(m.get(), got[0].get());  // one SkyMask shared
  // Not read again: the file gone, the cache still has it.
  fs::remove(png);
  EXPECT_EQ(masks.Get(png.string()).get(), got[0].get());
  // A mask that cannot be read fails every Get with its message, not only the first.
  const std::string missing = (dir_ / "missing_mask.png").string();
  for (int i = 0; i < 2; ++i) {
    try {
      masks.Get(missing);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("missing_mask.png"), std::string::npos) << e.what();
    }
  }
}

TEST_F(BatchTest, SummaryTableCountsReasons) {
  const std::string t = SummaryTable({{{"solved", true}, {"rms_residual_px", 0.2}, {"time_ms", 10.0}},
                                      {{"solved", true}, {"rms_residual_px", 0.4}, {"time_ms", 30.0}},
                                      {{"solved", false}, {"reason", "no stars"}, {"time_ms", 5.0}}});
  EXPECT_NE(t.find("solved                                    2"), std::string::npos) << t;
  EXPECT_NE(t.find("not solved: no stars"), std::string::npos) << t;
  EXPECT_NE(t.find("0.300 px"), std::string::npos) << t;
  EXPECT_NE(t.find("10.0 ms"), std::string::npos) << t;
}

}  // namespace
}  // namespace skyreg
