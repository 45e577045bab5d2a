// skyreg/util/shared_library.cc: dlopen / dlsym with InputError messages (see shared_library.h).
#include "skyreg/util/shared_library.h"

#include <dlfcn.h>

#include <utility>

#include "skyreg/util/error.h"

namespace skyreg {
namespace {

std::string LoaderMessage() {
  const char* message = dlerror();
  return message ? message : "unknown dynamic-loader error";
}

}  // namespace

SharedLibrary::SharedLibrary(std::string soname, std::string purpose)
    : soname_(std::move(soname)), purpose_(std::move(purpose)) {
  handle_ = dlopen(soname_.c_str(), RTLD_LAZY | RTLD_LOCAL);
  SKYREG_REQUIRE(handle_ != nullptr,
                 "cannot load the shared library " << soname_ << ", needed " << purpose_ << ": "
                                                   << LoaderMessage()
                                                   << " (is its package installed?)");
}

void* SharedLibrary::Symbol(const char* symbol) const {
  dlerror();  // clear a stale message
  void* address = dlsym(handle_, symbol);
  SKYREG_REQUIRE(address != nullptr,
                 "the shared library " << soname_ << " has no symbol " << symbol << ", needed "
                                       << purpose_ << ": " << LoaderMessage()
                                       << " (an incompatible version?)");
  return address;
}

}  // namespace skyreg
