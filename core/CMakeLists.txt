# coahrs C99 core: two static libraries (double and float) and their unit tests.
#
# Standalone (no Python needed):
#   cmake -S core -B build/core -G Ninja && cmake --build build/core && ctest --test-dir build/core --output-on-failure
# or as a subdirectory of the repository root CMakeLists.txt (which adds the Python module).
cmake_minimum_required(VERSION 3.15)

if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  project(coahrs_core VERSION 0.1.0 LANGUAGES C)
  set(COAHRS_CORE_STANDALONE ON)
else()
  set(COAHRS_CORE_STANDALONE OFF)
endif()

# Tests are ON for a standalone build and OFF under scikit-build (pip install).
if(DEFINED SKBUILD)
  set(_coahrs_tests_default OFF)
else()
  set(_coahrs_tests_default ON)
endif()
option(COAHRS_BUILD_TESTS "Build the C unit tests and register them with CTest" ${_coahrs_tests_default})
# Warnings are errors in the tests build only (users' compilers may warn differently).
option(COAHRS_WARNINGS_AS_ERRORS "Treat compiler warnings as errors (default: with the tests)" ${COAHRS_BUILD_TESTS})

# Proof builds (both OFF by default; see core/fuzz/README.md):
# - COAHRS_SANITIZE: everything (core, unit tests, the fuzz corpus replay) with AddressSanitizer and
#   UndefinedBehaviorSanitizer, any report fatal. GCC or Clang. Use its own build directory.
# - COAHRS_FUZZ: the libFuzzer harnesses fuzz_observer_double / fuzz_observer_float (core/fuzz).
#   Clang only: -DCMAKE_C_COMPILER=clang.
option(COAHRS_SANITIZE "Build with -fsanitize=address,undefined -fno-sanitize-recover=all" OFF)
option(COAHRS_FUZZ "Build the libFuzzer harnesses in core/fuzz (needs Clang)" OFF)
set(COAHRS_SANITIZER_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
if(COAHRS_SANITIZE)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    message(FATAL_ERROR "coahrs: COAHRS_SANITIZE needs GCC or Clang (not ${CMAKE_C_COMPILER_ID})")
  endif()
  # Directory-wide, so that every target below (libraries, tests, replay) is instrumented alike.
  add_compile_options(${COAHRS_SANITIZER_FLAGS})
  add_link_options(-fsanitize=address,undefined)
endif()
if(COAHRS_FUZZ AND NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "coahrs: COAHRS_FUZZ needs Clang with libFuzzer (-DCMAKE_C_COMPILER=clang; "
                      "Debian: apt-get install clang libclang-rt-dev)")
endif()

file(GLOB COAHRS_CORE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.c")
if(NOT COAHRS_CORE_SOURCES)
  message(FATAL_ERROR "coahrs: no sources found in ${CMAKE_CURRENT_SOURCE_DIR}/src")
endif()

# Warning set for the core and its tests (GCC and Clang; other compilers get their defaults).
# -Wdouble-promotion matters for the float build: an unsuffixed literal or a float passed to a
# double function silently computes in double on an FPU that only has single precision.
set(COAHRS_WARNING_FLAGS "")
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(COAHRS_WARNING_FLAGS -Wall -Wextra -Wpedantic -Wshadow -Wdouble-promotion -Wconversion
                           -Wstrict-prototypes -Wmissing-prototypes)
  if(COAHRS_WARNINGS_AS_ERRORS)
    list(APPEND COAHRS_WARNING_FLAGS -Werror)
  endif()
endif()

function(coahrs_c99 target)
  set_target_properties(${target} PROPERTIES
    C_STANDARD 99
    C_STANDARD_REQUIRED ON
    C_EXTENSIONS OFF)
  target_compile_options(${target} PRIVATE ${COAHRS_WARNING_FLAGS})
endfunction()

# libm: part of libc on some platforms (macOS, Windows); link it where it exists.
include(CheckLibraryExists)
check_library_exists(m sqrt "" COAHRS_HAVE_LIBM)

foreach(_precision IN ITEMS double float)
  if(_precision STREQUAL "double")
    set(_lib coahrs_core)
  else()
    set(_lib coahrs_core_f)
  endif()
  add_library(${_lib} STATIC ${COAHRS_CORE_SOURCES})
  add_library(coahrs::${_lib} ALIAS ${_lib})
  target_include_directories(${_lib} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:include>)
  coahrs_c99(${_lib})
  # Position-independent so that the static library can go into the Python extension module.
  set_target_properties(${_lib} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  if(_precision STREQUAL "float")
    # PUBLIC: every consumer must see the same coahrs_real typedef as the library.
    target_compile_definitions(${_lib} PUBLIC COAHRS_USE_FLOAT)
  endif()
  if(COAHRS_HAVE_LIBM)
    target_link_libraries(${_lib} PUBLIC m)
  endif()
endforeach()

if(COAHRS_BUILD_TESTS)
  enable_testing()
  set(COAHRS_TESTS quaternion lma observer extended rest bias acc_filter mag_monitor hard_iron joint_heading hinge_axes two_dof_axes)
  foreach(_name IN LISTS COAHRS_TESTS)
    foreach(_precision IN ITEMS double float)
      set(_exe test_${_name}_${_precision})
      add_executable(${_exe} tests/test_${_name}.c)
      coahrs_c99(${_exe})
      if(_precision STREQUAL "double")
        target_link_libraries(${_exe} PRIVATE coahrs_core)
      else()
        target_link_libraries(${_exe} PRIVATE coahrs_core_f)
      endif()
      add_test(NAME ${_name}_${_precision} COMMAND ${_exe})
      set_tests_properties(${_name}_${_precision} PROPERTIES TIMEOUT 120 LABELS "${_precision}")
    endforeach()
  endforeach()

  # The sanitizers must be able to fail: canaries with a heap overflow and a signed overflow. The
  # second one must also stop there (-fno-sanitize-recover), not print "survived".
  if(COAHRS_SANITIZE)
    set(_asan_src "${CMAKE_CURRENT_BINARY_DIR}/coahrs_asan_canary.c")
    file(WRITE "${_asan_src}"
      "#include <stdlib.h>\nint main(void) { volatile int i = 8; char *p = malloc(8); int r;\n"
      "  p[i] = 1; r = p[0]; free(p); return r; }\n")
    set(_ubsan_src "${CMAKE_CURRENT_BINARY_DIR}/coahrs_ubsan_canary.c")
    file(WRITE "${_ubsan_src}"
      "#include <limits.h>\n#include <stdio.h>\nint main(void) { volatile int i = INT_MAX; int j = i + 1;\n"
      "  printf(\"survived %d\\n\", j); return 0; }\n")
    foreach(_canary IN ITEMS asan ubsan)
      add_executable(coahrs_${_canary}_canary "${CMAKE_CURRENT_BINARY_DIR}/coahrs_${_canary}_canary.c")
      add_test(NAME sanitizer_${_canary}_canary COMMAND coahrs_${_canary}_canary)
    endforeach()
    set_tests_properties(sanitizer_asan_canary PROPERTIES
      PASS_REGULAR_EXPRESSION "AddressSanitizer: heap-buffer-overflow")
    set_tests_properties(sanitizer_ubsan_canary PROPERTIES
      PASS_REGULAR_EXPRESSION "runtime error: signed integer overflow" FAIL_REGULAR_EXPRESSION "survived")
  endif()

  # The fuzz harness's seed corpus and regression inputs (core/fuzz), replayed once each through
  # its standalone driver (any compiler, no libFuzzer needed): part of the sanitizer build's suite.
  if(COAHRS_SANITIZE)
    file(GLOB _fuzz_inputs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/*"
                                             "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions/*")
    list(FILTER _fuzz_inputs EXCLUDE REGEX "\\.(md|txt)$")
    foreach(_precision IN ITEMS double float)
      set(_exe fuzz_replay_${_precision})
      add_executable(${_exe} fuzz/fuzz_observer.c)
      coahrs_c99(${_exe})
      target_compile_definitions(${_exe} PRIVATE COAHRS_FUZZ_STANDALONE)
      if(_precision STREQUAL "double")
        target_link_libraries(${_exe} PRIVATE coahrs_core)
      else()
        target_link_libraries(${_exe} PRIVATE coahrs_core_f)
      endif()
      add_test(NAME fuzz_replay_${_precision} COMMAND ${_exe} ${_fuzz_inputs})
      set_tests_properties(fuzz_replay_${_precision} PROPERTIES TIMEOUT 300 LABELS "${_precision}")
    endforeach()
  endif()

  # No heap, no stdio, no process control in the core: inspect the undefined symbols of both
  # static libraries with nm.
  set(_nm "${CMAKE_NM}")
  if(NOT _nm)
    find_program(_nm NAMES nm llvm-nm)
  endif()
  if(_nm)
    add_test(NAME core_no_heap_no_stdio
      COMMAND ${CMAKE_COMMAND} "-DNM=${_nm}" -DREQUIRE_DEFINED=coahrs_observer_update
              -P ${CMAKE_CURRENT_SOURCE_DIR}/tests/check_symbols.cmake
              $<TARGET_FILE:coahrs_core> $<TARGET_FILE:coahrs_core_f>)
    # The checker must be able to fail: a canary library that calls malloc and printf.
    set(_canary_src "${CMAKE_CURRENT_BINARY_DIR}/coahrs_heap_canary.c")
    file(WRITE "${_canary_src}"
      "#include <stdio.h>\n#include <stdlib.h>\nvoid coahrs_observer_update(void);\n"
      "void coahrs_observer_update(void) { void *p = malloc(8); printf(\"%p\", p); free(p); }\n")
    add_library(coahrs_heap_canary STATIC "${_canary_src}")
    set_target_properties(coahrs_heap_canary PROPERTIES C_STANDARD 99)
    add_test(NAME core_no_heap_checker_selftest
      COMMAND ${CMAKE_COMMAND} "-DNM=${_nm}" -DREQUIRE_DEFINED=coahrs_observer_update
              -P ${CMAKE_CURRENT_SOURCE_DIR}/tests/check_symbols.cmake
              $<TARGET_FILE:coahrs_heap_canary>)
    # Passes only if the checker rejects the canary for its malloc call (not for any other error).
    set_tests_properties(core_no_heap_checker_selftest PROPERTIES
      PASS_REGULAR_EXPRESSION "forbidden[\r\n\t ]+symbols:[\r\n\t ]*[A-Za-z0-9_;]*malloc")
  else()
    message(WARNING "coahrs: nm not found; the no-heap symbol test is not registered")
  endif()
endif()

# libFuzzer harnesses: the core's sources compiled into each harness with coverage instrumentation.
#   ./fuzz_observer_double -max_total_time=60 corpus_dir   (corpus_dir: a copy of core/fuzz/corpus)
if(COAHRS_FUZZ)
  foreach(_precision IN ITEMS double float)
    set(_exe fuzz_observer_${_precision})
    add_executable(${_exe} fuzz/fuzz_observer.c ${COAHRS_CORE_SOURCES})
    target_include_directories(${_exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    coahrs_c99(${_exe})
    target_compile_options(${_exe} PRIVATE -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
                                           -fno-omit-frame-pointer -g)
    target_link_options(${_exe} PRIVATE -fsanitize=fuzzer,address,undefined)
    if(_precision STREQUAL "float")
      target_compile_definitions(${_exe} PRIVATE COAHRS_USE_FLOAT)
    endif()
    if(COAHRS_HAVE_LIBM)
      target_link_libraries(${_exe} PRIVATE m)
    endif()
  endforeach()
endif()
