// Tests of SharedLibrary (dlopen / dlsym facade): a missing library or symbol is an InputError
// naming it and what needs it; a present one gives working function pointers.
#include "skyreg/util/shared_library.h"

#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "skyreg/util/error.h"

namespace skyreg {
namespace {

std::string MessageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

TEST(SharedLibrary, MissingLibraryIsInputErrorNamingItAndItsPurpose) {
  const std::string message =
      MessageOf([] { SharedLibrary("libskyreg-no-such-library.so.7", "to test the message"); });
  EXPECT_NE(message.find("libskyreg-no-such-library.so.7"), std::string::npos) << message;
  EXPECT_NE(message.find("needed to test the message"), std::string::npos) << message;
}

TEST(SharedLibrary, MissingSymbolIsInputErrorNamingIt) {
  // libm is in every glibc system; its SONAME on Linux x86-64 and arm64 is libm.so.6.
  const SharedLibrary libm("libm.so.6", "to test the message");
  const std::string message = MessageOf([&] { libm.Symbol("skyreg_no_such_symbol"); });
  EXPECT_NE(message.find("libm.so.6"), std::string::npos) << message;
  EXPECT_NE(message.find("skyreg_no_such_symbol"), std::string::npos) << message;
  EXPECT_NE(message.find("needed to test the message"), std::string::npos) << message;
}

TEST(SharedLibrary, FunctionIsCallable) {
  const SharedLibrary libm("libm.so.6", "to test");
  const auto hypot_fn = libm.Function<double (*)(double, double)>("hypot");
  EXPECT_EQ(hypot_fn(3.0, 4.0), 5.0);  // 3-4-5: exact in double, so any hypot gives 5
}

}  // namespace
}  // namespace skyreg
