# Libraries skyreg opens at run time instead of linking (util/shared_library.h says why: Debian's
# cfitsio pulls libcurl-gnutls and ~30 libraries behind it, cairo X11/xcb/fontconfig/freetype;
# together ~8 ms of every process start, before main, for runs that read no FITS file and draw
# no PNG). Included by the top-level CMakeLists.txt after pkg_check_modules(CFITSIO / CAIRO).
#
# For each of them this defines
#   SKYREG_<NAME>_SONAME    the SONAME of the library pkg-config resolved (objdump -p), which the
#                           facade dlopens (cache variable: set it to override);
#   skyreg_<name>_headers   an INTERFACE target with the include directories and flags only
#                           (no library), for the facade and its callers.
# Tests that write or read fixtures with the library itself still link PkgConfig::<NAME>.

# skyreg_lazy_library(NAME PREFIX FILE_REGEX): PREFIX is the pkg_check_modules prefix.
function(skyreg_lazy_library name prefix file_regex)
  string(TOLOWER ${name} lower)
  if(NOT SKYREG_${name}_SONAME)
    set(file "")
    foreach(candidate ${${prefix}_LINK_LIBRARIES})
      if(candidate MATCHES "${file_regex}")
        set(file ${candidate})
        break()
      endif()
    endforeach()
    set(soname "")
    if(file AND CMAKE_OBJDUMP)
      execute_process(COMMAND ${CMAKE_OBJDUMP} -p ${file} OUTPUT_VARIABLE dump
                      ERROR_QUIET RESULT_VARIABLE result)
      if(result EQUAL 0 AND dump MATCHES "SONAME +([^ \t\r\n]+)")
        set(soname ${CMAKE_MATCH_1})
      endif()
    endif()
    if(NOT soname)
      message(FATAL_ERROR "skyreg: cannot read the SONAME of ${lower} ('${file}' from pkg-config, "
                          "objdump '${CMAKE_OBJDUMP}'); set -DSKYREG_${name}_SONAME=lib....so.N")
    endif()
    set(SKYREG_${name}_SONAME ${soname} CACHE STRING "SONAME of ${lower}, opened at run time")
  endif()
  message(STATUS "skyreg: ${lower} is loaded at run time as ${SKYREG_${name}_SONAME}")
  add_library(skyreg_${lower}_headers INTERFACE)
  target_include_directories(skyreg_${lower}_headers INTERFACE ${${prefix}_INCLUDE_DIRS})
  target_compile_options(skyreg_${lower}_headers INTERFACE ${${prefix}_CFLAGS_OTHER})
endfunction()

skyreg_lazy_library(CFITSIO CFITSIO "libcfitsio[^/]*\\.so")
skyreg_lazy_library(CAIRO CAIRO "libcairo\\.so")
