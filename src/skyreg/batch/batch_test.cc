// Manifests, seed chains, shards and the JSON-lines file of batch/ (the solving itself is
// tested end to end by python/tests/test_batch.py against `skyreg solve`).
#include "skyreg/batch/batch.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <set>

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
                           "{\"image\": \"sub/c.fits\", \"camera\": \"east\", \"hints\": {\"focal_mm\": 50}}\n");
  const std::vector<BatchFrame> f = ReadManifest(m);
  ASSERT_EQ(f.size(), 3u);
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
  const auto state = ReadResumeState(dir_ / "out");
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
