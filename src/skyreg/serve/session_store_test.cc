// Tests of skyreg/serve/session_store.h on a fake clock: expiry, the cap, the file's contents.
#include "skyreg/serve/session_store.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"

namespace skyreg {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int64_t kDay = 86400;

class SessionStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("skyreg_session_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path File() const { return dir_ / "sessions.json"; }
  json OnDisk() const { return json::parse(ReadFileToString(File()))["sessions"]; }
  SessionStore Store(size_t cap = 100) {
    return SessionStore(File(), 7 * kDay, cap, [this] { return now_; });
  }

  fs::path dir_;
  int64_t now_ = 1800000000;
};

TEST_F(SessionStoreTest, ASessionUnusedForLongerThanTheLifetimeIsRefusedAndRemoved) {
  SessionStore store = Store();
  const std::string a = store.Create(), b = store.Create();
  now_ += 6 * kDay;
  EXPECT_EQ(store.Use(b), SessionState::kValid);  // b used on day 6, a not since day 0
  now_ += kDay + 1;                               // 7 days and 1 s after a's last use
  EXPECT_EQ(store.Use(a), SessionState::kExpired);
  EXPECT_FALSE(OnDisk().contains(a));
  EXPECT_EQ(store.Use(a), SessionState::kUnknown);  // forgotten
  EXPECT_EQ(store.Use(b), SessionState::kValid);    // 1 day since its use
  EXPECT_EQ(OnDisk()[b].get<int64_t>(), now_);      // the use was written (older than a minute)
}

TEST_F(SessionStoreTest, ExpiredSessionsAreDroppedFromTheFileAtStart) {
  const std::string old_key = "0123456789abcdef0123456789abcdef", new_key = "fedcba9876543210fedcba9876543210";
  std::ofstream(File()) << json({{"sessions", {{old_key, now_ - 8 * kDay}, {new_key, now_ - kDay}}}}).dump();
  SessionStore store = Store();
  EXPECT_FALSE(OnDisk().contains(old_key));
  EXPECT_TRUE(OnDisk().contains(new_key));
  EXPECT_EQ(store.Use(old_key), SessionState::kUnknown);
  EXPECT_EQ(store.Use(new_key), SessionState::kValid);
}

TEST_F(SessionStoreTest, TheFileStaysWithinTheCapTheLeastRecentlyUsedGoFirst) {
  SessionStore store = Store(3);
  std::vector<std::string> keys;
  for (int i = 0; i < 5; ++i) {
    keys.push_back(store.Create());
    now_ += 120;
  }
  EXPECT_EQ(store.size(), 3u);
  EXPECT_EQ(OnDisk().size(), 3u);
  EXPECT_EQ(store.Use(keys[0]), SessionState::kUnknown);
  EXPECT_EQ(store.Use(keys[1]), SessionState::kUnknown);
  EXPECT_EQ(store.Use(keys[2]), SessionState::kValid);  // now the most recently used
  store.Create();
  EXPECT_EQ(store.Use(keys[3]), SessionState::kUnknown);
  EXPECT_EQ(store.Use(keys[2]), SessionState::kValid);
}

TEST_F(SessionStoreTest, TheFirstFormAndDamagedFiles) {
  std::ofstream(File()) << R"(["aaaa", "bbbb"])";
  {
    SessionStore store = Store();
    EXPECT_EQ(store.Use("aaaa"), SessionState::kValid);  // taken as used at start
    EXPECT_EQ(OnDisk()["bbbb"].get<int64_t>(), now_);    // rewritten in the new form
  }
  std::ofstream(File()) << R"({"sessions": {"k": "yesterday"}})";
  EXPECT_THROW(Store(), InputError);
  std::ofstream(File()) << R"({"other": 1})";
  EXPECT_THROW(Store(), InputError);
}

}  // namespace
}  // namespace skyreg
