#include "skyreg/util/error.h"

namespace skyreg::util_internal {

void ThrowInternal(const char* file, int line, const char* condition,
                   const std::string& message) {
  std::ostringstream os;
  os << "internal error at " << file << ":" << line << ": check failed: " << condition;
  if (!message.empty()) os << ": " << message;
  throw InternalError(os.str());
}

}  // namespace skyreg::util_internal
