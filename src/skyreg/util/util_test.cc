#include <gtest/gtest.h>

#include "skyreg/util/error.h"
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

}  // namespace
}  // namespace skyreg
