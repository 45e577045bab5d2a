// skyreg/util/error.h: the project's exceptions and checks.
//
// Two kinds of failure leave library code as exceptions (never exit() or abort()):
//  - InputError: the caller's data is wrong (a malformed file, a missing JSON key, an out-of-range
//    option). The message names the file / field and what was expected.
//  - InternalError: an invariant of skyreg itself is broken (a bug). The message carries the
//    source location and the failed condition.
// Expected, data-dependent outcomes ("no stars found", "not identified", "not converged") are NOT
// exceptions: they are values with a reason in the relevant XxxSummary.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace skyreg {

// Base of every exception skyreg throws.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Bad input: files, fields, options.
class InputError : public Error {
 public:
  using Error::Error;
};

// A broken invariant inside skyreg.
class InternalError : public Error {
 public:
  using Error::Error;
};

namespace util_internal {
[[noreturn]] void ThrowInternal(const char* file, int line, const char* condition,
                                const std::string& message);
}  // namespace util_internal

}  // namespace skyreg

// SKYREG_REQUIRE(cond, message-stream): throws InputError(message) when cond is false.
//   SKYREG_REQUIRE(width > 0, path << ": NAXIS1 must be positive, got " << width);
#define SKYREG_REQUIRE(cond, msg)              \
  do {                                         \
    if (!(cond)) {                             \
      std::ostringstream skyreg_os_;           \
      skyreg_os_ << msg;                       \
      throw ::skyreg::InputError(skyreg_os_.str()); \
    }                                          \
  } while (0)

// SKYREG_CHECK(cond, message-stream): throws InternalError with file:line when cond is false.
#define SKYREG_CHECK(cond, msg)                                                  \
  do {                                                                           \
    if (!(cond)) {                                                               \
      std::ostringstream skyreg_os_;                                             \
      skyreg_os_ << msg;                                                         \
      ::skyreg::util_internal::ThrowInternal(__FILE__, __LINE__, #cond, skyreg_os_.str()); \
    }                                                                            \
  } while (0)
