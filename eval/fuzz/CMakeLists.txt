# Fuzz targets (docs/fuzzing.md). Each target is one LLVMFuzzerTestOneInput; it is built
#  - always (with the tests) as fuzz_replay_<name>: the target + replay_main.cc (g++, no
#    libFuzzer), and CTest test Fuzz.Replay.<name> replays corpus/<name> and crashers/<name>;
#  - with -DSKYREG_FUZZ=ON (clang, see `make fuzz`) as fuzz_<name>: the target linked with
#    libFuzzer, ASan and UBSan.
# Each target links the module libraries it exercises (never another module's .cc file).
set(FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})
if(SKYREG_FUZZ)
  add_custom_target(fuzz_all)  # `make fuzz` builds only this (and the libraries it needs)
endif()

# skyreg_fuzz_target(NAME SRCS ... DEFINE FORMAT DEPS ...)
function(skyreg_fuzz_target name)
  cmake_parse_arguments(ARG "" "FORMAT" "SRCS;DEPS" ${ARGN})
  set(variants)
  if(SKYREG_BUILD_TESTS)
    list(APPEND variants replay)
  endif()
  if(SKYREG_FUZZ)
    list(APPEND variants fuzz)
  endif()
  foreach(variant ${variants})
    if(variant STREQUAL "replay")
      set(target fuzz_replay_${name})
      add_executable(${target} ${ARG_SRCS} ${FUZZ_DIR}/replay_main.cc)
    else()
      set(target fuzz_${name})
      add_executable(${target} ${ARG_SRCS})
      target_link_options(${target} PRIVATE -fsanitize=fuzzer)
      add_dependencies(fuzz_all ${target})
    endif()
    target_link_libraries(${target} PRIVATE ${ARG_DEPS})
    target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR})
    if(ARG_FORMAT)
      target_compile_definitions(${target} PRIVATE SKYREG_FUZZ_FORMAT=${ARG_FORMAT})
    endif()
    set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  endforeach()
  if(SKYREG_BUILD_TESTS)
    add_test(NAME Fuzz.Replay.${name}
             COMMAND fuzz_replay_${name} ${FUZZ_DIR}/corpus/${name} ${FUZZ_DIR}/crashers/${name})
    set_tests_properties(Fuzz.Replay.${name} PROPERTIES TIMEOUT 120)
  endif()
endfunction()

foreach(format fits png tiff jpeg raw any)
  skyreg_fuzz_target(image_${format} FORMAT ${format}
    SRCS ${FUZZ_DIR}/image_fuzz.cc DEPS skyreg_image skyreg_solve)
endforeach()
# One target per tile compression of FITS (the input is one tile; fits_tile_fuzz.cc).
foreach(codec rice gzip1 gzip2 hcompress plio nocompress bzip2)
  skyreg_fuzz_target(fits_tile_${codec} FORMAT ${codec}
    SRCS ${FUZZ_DIR}/fits_tile_fuzz.cc DEPS skyreg_image)
endforeach()
foreach(format kstars kstars_binary hip1 hip2 tycho2 csv auto)
  skyreg_fuzz_target(catalog_${format} FORMAT ${format}
    SRCS ${FUZZ_DIR}/catalog_fuzz.cc DEPS skyreg_catalog)
endforeach()
skyreg_fuzz_target(rig SRCS ${FUZZ_DIR}/rig_fuzz.cc DEPS skyreg_rig skyreg_solve)
skyreg_fuzz_target(wcs SRCS ${FUZZ_DIR}/wcs_fuzz.cc DEPS skyreg_calibrate)

# The bad-input table (docs/fuzzing.md): every row runs the skyreg program on a hostile input
# and checks the exit code and the words of the message; one CTest test per row.
if(SKYREG_BUILD_TESTS)
  execute_process(COMMAND /usr/bin/python3 ${FUZZ_DIR}/bad_input_test.py --list
                  OUTPUT_VARIABLE BAD_INPUT_ROWS OUTPUT_STRIP_TRAILING_WHITESPACE
                  RESULT_VARIABLE BAD_INPUT_LIST_RESULT)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${FUZZ_DIR}/bad_input_test.py)
  if(BAD_INPUT_LIST_RESULT EQUAL 0)
    add_test(NAME BadInput.Setup
             COMMAND /usr/bin/python3 ${FUZZ_DIR}/bad_input_test.py $<TARGET_FILE:skyreg> --setup)
    set_tests_properties(BadInput.Setup PROPERTIES FIXTURES_SETUP BadInput TIMEOUT 300)
    foreach(row ${BAD_INPUT_ROWS})
      add_test(NAME BadInput.${row}
               COMMAND /usr/bin/python3 ${FUZZ_DIR}/bad_input_test.py $<TARGET_FILE:skyreg>
                       --row ${row})
      set_tests_properties(BadInput.${row} PROPERTIES FIXTURES_REQUIRED BadInput TIMEOUT 180)
    endforeach()
  else()
    message(WARNING "bad_input_test.py --list failed (astropy/numpy missing?): no BadInput tests")
  endif()
endif()

# The blind pattern index (blind/pattern_index.cc; built by the blind module's owner).
if(TARGET skyreg_blind)
  skyreg_fuzz_target(pattern_index SRCS ${FUZZ_DIR}/pattern_index_fuzz.cc DEPS skyreg_blind)
endif()
