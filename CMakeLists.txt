# coahrs: C99 core (core/) and its Python extension modules coahrs._core (double) and
# coahrs._core_f (float, COAHRS_USE_FLOAT), both nanobind, both from python/coahrs/_core.cpp.
#
#   pip install .                                   # scikit-build-core: core + module, no C tests
#   cmake -S . -B build -G Ninja -DCOAHRS_BUILD_PYTHON=OFF && cmake --build build && ctest --test-dir build
#   cmake -S core -B build/core -G Ninja ...         # the core alone, no Python at all
cmake_minimum_required(VERSION 3.15)

project(coahrs VERSION 0.1.0 LANGUAGES C)

if(DEFINED SKBUILD)
  set(_coahrs_tests_default OFF)
else()
  set(_coahrs_tests_default ON)
endif()
option(COAHRS_BUILD_TESTS "Build the C unit tests and register them with CTest" ${_coahrs_tests_default})
option(COAHRS_BUILD_PYTHON "Build the Python extension module coahrs._core (needs Python and nanobind)" ON)

if(COAHRS_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(core)

if(COAHRS_BUILD_PYTHON)
  if(CMAKE_VERSION VERSION_LESS 3.18)
    message(FATAL_ERROR "coahrs: the Python module needs CMake >= 3.18 (FindPython Development.Module)")
  endif()
  enable_language(CXX)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  set(CMAKE_CXX_EXTENSIONS OFF)

  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  endif()

  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  # nanobind ships its CMake package inside the Python package (a build requirement of pyproject).
  if(NOT nanobind_DIR AND NOT nanobind_ROOT)
    execute_process(
      COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
      OUTPUT_VARIABLE nanobind_ROOT
      OUTPUT_STRIP_TRAILING_WHITESPACE
      RESULT_VARIABLE _nb_rc)
    if(NOT _nb_rc EQUAL 0)
      message(FATAL_ERROR "coahrs: nanobind not found for ${Python_EXECUTABLE} "
                          "(pip install nanobind, or configure with -DCOAHRS_BUILD_PYTHON=OFF)")
    endif()
  endif()
  find_package(nanobind CONFIG REQUIRED)

  # Two modules from one binding source: coahrs._core on the double core, coahrs._core_f on the
  # float core (coahrs_core_f carries COAHRS_USE_FLOAT to its users; _core.cpp picks the module
  # name and its `real` type from it). coahrs.estimate(..., dtype=numpy.float32) selects _core_f.
  # NB_STATIC: libnanobind linked into the module; NOMINSIZE: -O3 rather than -Os for the binding.
  foreach(_module IN ITEMS _core _core_f)
    if(_module STREQUAL "_core")
      set(_lib coahrs_core)
    else()
      set(_lib coahrs_core_f)
    endif()
    nanobind_add_module(${_module} NB_STATIC NOMINSIZE python/coahrs/_core.cpp python/coahrs/_core_joint.cpp)
    target_link_libraries(${_module} PRIVATE ${_lib})
    if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
      target_compile_options(${_module} PRIVATE -Wall -Wextra)
    endif()
    # Both modules hold a copy of the core under the same C names: keep them private to each
    # module (no symbol exported from the static library, no interposition between the two).
    if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
      target_link_options(${_module} PRIVATE "LINKER:--exclude-libs,ALL")
    endif()
    # scikit-build-core installs into the wheel's platlib: coahrs/_core*.so next to the Python files.
    install(TARGETS ${_module} LIBRARY DESTINATION coahrs)
  endforeach()
  # In the modules the core's functions are internal: hidden visibility lets the compiler call
  # one unit of the core from another directly (no PLT). The static libraries' own users are unaffected.
  set_target_properties(coahrs_core coahrs_core_f PROPERTIES C_VISIBILITY_PRESET hidden)
  # sqrt, exp, ... need not set errno (nothing reads it): sqrt becomes the bare instruction, without
  # the branch to the library for negative arguments, and sin/cos pairs may share one sincos call.
  # The results are the same, bit for bit (bench/README.md, "Speed").
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(coahrs_core PRIVATE -fno-math-errno)
    target_compile_options(coahrs_core_f PRIVATE -fno-math-errno)
  endif()
endif()
