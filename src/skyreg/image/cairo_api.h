// skyreg/image/cairo_api.h: cairo, loaded on first use (internal header of image).
// Only preview.cc (the overlay facade) includes it; see util/shared_library.h for why cairo is
// not linked: it pulls X11, xcb, fontconfig, freetype and pixman into every start-up (~2.6 ms
// measured), and only overlays draw.
//
// Cairo() returns a table of pointers to exactly the cairo functions skyreg calls, each of its
// prototype's type (decltype of the declaration in cairo.h, so every call is type-checked), named
// as in cairo: `Cairo().cairo_stroke(cr)`. A function not in SKYREG_CAIRO_FUNCTIONS is a compile
// error: add it to the list.
#pragma once

#include <cairo.h>

namespace skyreg::image_internal {

#define SKYREG_CAIRO_FUNCTIONS(X)   \
  X(cairo_arc)                      \
  X(cairo_create)                   \
  X(cairo_destroy)                  \
  X(cairo_fill)                     \
  X(cairo_image_surface_create)     \
  X(cairo_image_surface_get_data)   \
  X(cairo_image_surface_get_stride) \
  X(cairo_line_to)                  \
  X(cairo_move_to)                  \
  X(cairo_new_path)                 \
  X(cairo_scale)                    \
  X(cairo_select_font_face)         \
  X(cairo_set_font_size)            \
  X(cairo_set_line_width)           \
  X(cairo_set_source_rgb)           \
  X(cairo_status_to_string)         \
  X(cairo_stroke)                   \
  X(cairo_stroke_preserve)          \
  X(cairo_surface_destroy)          \
  X(cairo_surface_flush)            \
  X(cairo_surface_mark_dirty)       \
  X(cairo_surface_status)           \
  X(cairo_text_path)                \
  X(cairo_translate)

struct CairoApi {
#define SKYREG_CAIRO_MEMBER(name) decltype(&::name) name = nullptr;
  SKYREG_CAIRO_FUNCTIONS(SKYREG_CAIRO_MEMBER)
#undef SKYREG_CAIRO_MEMBER
};

// The table, loaded once per process on the first call (thread-safe: a function-local static).
// Throws InputError when the library (SKYREG_CAIRO_SONAME, from the build) or one of its
// functions is missing, naming it and "to draw PNG overlays"; a failed load is retried on the
// next call.
const CairoApi& Cairo();

}  // namespace skyreg::image_internal
