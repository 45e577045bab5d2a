// util/json_read.h: the depth cap and the bounded excerpts (issue 25: JSON nested 100,000 deep
// overflowed the stack; messages printed user values whole).
#include "skyreg/util/json_read.h"

#include <gtest/gtest.h>

#include <string>

namespace skyreg {
namespace {

std::string Nested(int depth, const std::string& inner = "1") {
  return std::string(depth, '[') + inner + std::string(depth, ']');
}

TEST(ParseJson, RefusesNesting100000DeepWithAClearMessage) {
  try {
    ParseJson(Nested(100000), "rig.json");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("rig.json"), std::string::npos) << message;
    EXPECT_NE(message.find("nested deeper than 64 levels"), std::string::npos) << message;
    EXPECT_NE(message.find("at byte 64"), std::string::npos) << message;  // the 65th '['
    EXPECT_LT(message.size(), 200u);
  }
}

TEST(ParseJson, AcceptsTheLimitAndCountsOnlyStructure) {
  EXPECT_EQ(ParseJson(Nested(64), "x").dump(), Nested(64));
  EXPECT_THROW(ParseJson(Nested(65), "x"), InputError);
  // Brackets inside strings (and escaped quotes) are not nesting.
  const std::string text = R"({"a": ")" + std::string(1000, '[') + R"(\"[[", "b": [{}]})";
  EXPECT_EQ(ParseJson(text, "x").at("b").dump(), "[{}]");
  // Objects count as arrays do.
  std::string objects;
  for (int i = 0; i < 65; ++i) objects += "{\"k\":";
  objects += "1" + std::string(65, '}');
  EXPECT_THROW(ParseJson(objects, "x"), InputError);
}

TEST(ParseJson, SyntaxErrorsAreInputErrorsWithABoundedMessage) {
  const std::string long_token = "\"" + std::string(1000000, 'x');  // an unterminated string
  try {
    ParseJson(long_token, "m.txt:3");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind("m.txt:3: not valid JSON: ", 0), 0u) << message.substr(0, 200);
    EXPECT_LT(message.size(), 300u);
  }
}

TEST(JsonExcerpt, IsShortWhateverTheValue) {
  const nlohmann::json huge_string = std::string(1000000, 'y');
  EXPECT_LE(JsonExcerpt(huge_string).size(), 83u);
  EXPECT_EQ(JsonExcerpt(huge_string).substr(0, 5), "\"yyyy");
  const nlohmann::json deep = ParseJson(Nested(60), "x");
  EXPECT_EQ(JsonExcerpt(deep), "[[[...]]]");
  nlohmann::json big_array = nlohmann::json::array();
  for (int i = 0; i < 100000; ++i) big_array.push_back(i);
  const std::string excerpt = JsonExcerpt(big_array);
  EXPECT_LE(excerpt.size(), 83u);
  EXPECT_EQ(excerpt.substr(0, 8), "[0, 1, 2");
  EXPECT_EQ(JsonExcerpt(nlohmann::json(2.5)), "2.5");
  EXPECT_EQ(JsonExcerpt(nlohmann::json({{"a", 1}})), "{\"a\": 1}");
  // A cut inside a multi-byte character does not throw (nlohmann refuses invalid UTF-8).
  std::string accents;
  for (int i = 0; i < 100; ++i) accents += "\xc3\xa9";
  EXPECT_NO_THROW(JsonExcerpt(nlohmann::json(accents), 41));
}

}  // namespace
}  // namespace skyreg
