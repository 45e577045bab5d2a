// skyreg/util/cfitsio_api.cc: the cfitsio table (see cfitsio_api.h).
#include "skyreg/util/cfitsio_api.h"

#include "skyreg/util/shared_library.h"

#ifndef SKYREG_CFITSIO_SONAME
#error "SKYREG_CFITSIO_SONAME (the SONAME of the cfitsio found by CMake) must be defined"
#endif

namespace skyreg {
namespace {

CfitsioApi Load() {
  static const SharedLibrary library(SKYREG_CFITSIO_SONAME,
                                     "to read or write FITS files (cfitsio)");
  CfitsioApi api;
#define SKYREG_CFITSIO_RESOLVE(name) api.name = library.Function<decltype(&::name)>(#name);
  SKYREG_CFITSIO_FUNCTIONS(SKYREG_CFITSIO_RESOLVE)
#undef SKYREG_CFITSIO_RESOLVE
  return api;
}

}  // namespace

const CfitsioApi& Cfitsio() {
  static const CfitsioApi api = Load();
  return api;
}

}  // namespace skyreg
