// skyreg/util/shared_library.h: a C library opened at run time (dlopen), for the heavy optional
// dependencies that most runs never call.
//
// Why: the dynamic loader resolves every DT_NEEDED library of the executable before main, with all
// their own dependencies. Debian's libcfitsio pulls libcurl-gnutls and ~30 libraries behind it
// (gnutls, krb5, ldap, ssh2, ...), libcairo pulls X11/xcb/fontconfig/freetype/pixman; measured on
// a hello-world linked against skyreg's libraries: 11.3 ms of start-up with all of them, 4.9 ms
// without cfitsio, ~2.6 ms less again without cairo. A JPEG solve needs neither, so
// image/cairo_api.h and util/cfitsio_api.h open them through this class on first use.
//
// Errors are InputError naming the library, what needs it and the loader's own message.
#pragma once

#include <string>

namespace skyreg {

class SharedLibrary {
 public:
  // Opens `soname` or throws InputError("cannot load the shared library <soname>, needed
  // <purpose>: <dlerror>"). `purpose` completes "needed ...", e.g. "to read or write FITS files".
  // RTLD_LAZY: the library's own calls into its dependencies bind on first call (with RTLD_NOW
  // opening cfitsio took ~14 ms instead of ~7.6, measured on the orion_belt solve with --wcs
  // before WriteWcsHeader stopped using cfitsio); the functions skyreg calls are all checked by
  // Symbol() when the facade's table is built. RTLD_LOCAL: nothing else binds to its symbols.
  // The library stays loaded for the life of the process (never dlclose'd: the function
  // pointers taken from it are kept in process-wide tables).
  SharedLibrary(std::string soname, std::string purpose);
  SharedLibrary(const SharedLibrary&) = delete;
  SharedLibrary& operator=(const SharedLibrary&) = delete;

  // The address of `symbol`, or throws InputError naming the library, the symbol and the purpose.
  void* Symbol(const char* symbol) const;

  // Symbol() cast to the function-pointer type F (the prototype comes from the library's header,
  // so the compiler checks every call: `Function<decltype(&ffclos)>("ffclos")`).
  template <typename F>
  F Function(const char* symbol) const {
    return reinterpret_cast<F>(Symbol(symbol));
  }

  const std::string& soname() const { return soname_; }

 private:
  std::string soname_;
  std::string purpose_;
  void* handle_ = nullptr;
};

}  // namespace skyreg
