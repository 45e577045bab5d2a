// skyreg/image/cairo_api.cc: the cairo table (see cairo_api.h).
#include "skyreg/image/cairo_api.h"

#include "skyreg/util/shared_library.h"

#ifndef SKYREG_CAIRO_SONAME
#error "SKYREG_CAIRO_SONAME (the SONAME of the cairo found by CMake) must be defined"
#endif

namespace skyreg::image_internal {
namespace {

CairoApi Load() {
  static const SharedLibrary library(SKYREG_CAIRO_SONAME,
                                     "to draw PNG overlays, previews and plots (cairo)");
  CairoApi api;
#define SKYREG_CAIRO_RESOLVE(name) api.name = library.Function<decltype(&::name)>(#name);
  SKYREG_CAIRO_FUNCTIONS(SKYREG_CAIRO_RESOLVE)
#undef SKYREG_CAIRO_RESOLVE
  return api;
}

}  // namespace

const CairoApi& Cairo() {
  static const CairoApi api = Load();
  return api;
}

}  // namespace skyreg::image_internal
