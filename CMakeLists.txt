cmake_minimum_required(VERSION 3.20)
project(clscatter VERSION 0.1.0 LANGUAGES C CXX)
include(cmake/CheckVersion.cmake)  # the header's CLS_VERSION_* must agree

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(CLS_BUILD_TESTS "Build the CMocka tests" ON)
option(CLS_BUILD_TOOLS "Build the tools (benchmark)" ON)
option(CLS_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer (tools/sanitize.sh)" OFF)
option(CLS_FUZZ "Build the libFuzzer targets fuzz_gltf, fuzz_ply, fuzz_csv (clang only; tools/fuzz.sh)" OFF)

# What the build links, each from a Debian 12 package that tools/install-deps.sh
# installs: OpenCL headers and ICD loader (opencl-headers, ocl-icd-opencl-dev;
# PoCL, pocl-opencl-icd, is the device the tests run on), OpenEXR and libpng
# for the images (libopenexr-dev, libpng-dev), nlohmann/json under the strict
# glTF reader (nlohmann-json3-dev), OpenVDB for .vdb volumes in and out
# (libopenvdb-dev), and for the tests CMocka (libcmocka-dev) and OpenImageIO
# (libopenimageio-dev), which reads the images back independently of the
# writers. The library does not link OpenImageIO: its 260 shared libraries
# took 0.27-0.31 s to load at every start of the command-line tool.
find_package(OpenCL REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_package(PNG REQUIRED)
# glTF: the adapter reads the JSON with nlohmann/json (the parser tinygltf itself
# uses) and reads geometry strictly; tinygltf 2.7 replaces invalid values with
# defaults (a byteOffset of -12 becomes 0), which renders the wrong shape.
find_package(nlohmann_json CONFIG REQUIRED)
find_package(Threads REQUIRED)
# OpenVDB (libopenvdb-dev; its headers need Boost, libboost-iostreams-dev):
# Debian ships FindOpenVDB.cmake under the library folder, not on CMake's
# module path. Imath first, so that OpenVDB's Half symbols link.
file(GLOB CLS_OPENVDB_MODULE_DIRS /usr/lib/*/cmake/OpenVDB /usr/lib/cmake/OpenVDB
     /usr/local/lib/cmake/OpenVDB)
list(APPEND CMAKE_MODULE_PATH ${CLS_OPENVDB_MODULE_DIRS})
find_package(Imath CONFIG REQUIRED)
find_package(OpenVDB REQUIRED COMPONENTS openvdb)

# Kernels: plain .cl files, embedded into the library as C arrays at build time.
# The shared header comes first: it is included by host C and by OpenCL C; then
# the helpers (grid, phase, ray), then one file a stage's kernels.
set(CLS_KERNEL_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/cls_shared.h
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/grid.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/phase.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/ray.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/field.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/direct.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/binning.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/scatter.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/farfield.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/update.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/resample.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/march.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/pathtrace.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/kernels/probe.cl)
set(CLS_EMBEDDED_C ${CMAKE_CURRENT_BINARY_DIR}/cls_kernels_embedded.c)
string(REPLACE ";" "|" CLS_KERNEL_LIST "${CLS_KERNEL_SOURCES}")
add_custom_command(
  OUTPUT ${CLS_EMBEDDED_C}
  COMMAND ${CMAKE_COMMAND} -DOUT=${CLS_EMBEDDED_C} "-DFILES=${CLS_KERNEL_LIST}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/EmbedKernels.cmake
  DEPENDS ${CLS_KERNEL_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/EmbedKernels.cmake
  COMMENT "Embedding OpenCL kernels" VERBATIM)

# The default phase function: the Lorenz-Mie table of assets/ (made by
# `clscatter mie -o assets/mie-reff10-veff0.1.csv`), carried by the library.
set(CLS_ASSET_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/assets/mie-reff10-veff0.1.csv)
set(CLS_ASSETS_C ${CMAKE_CURRENT_BINARY_DIR}/cls_assets_embedded.c)
add_custom_command(
  OUTPUT ${CLS_ASSETS_C}
  COMMAND ${CMAKE_COMMAND} -DOUT=${CLS_ASSETS_C} -DFILES=${CLS_ASSET_SOURCES} -DPREFIX=cls_asset
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/EmbedKernels.cmake
  DEPENDS ${CLS_ASSET_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/EmbedKernels.cmake
  COMMENT "Embedding the default phase table" VERBATIM)

# The library: host/ holds one folder a layer (README, "Layout"); calls go down
# only: stages -> {physics, device, io} -> model -> core (tools/check_layers.sh).
file(GLOB_RECURSE CLS_HOST_C CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/host/*.c)
file(GLOB_RECURSE CLS_HOST_CXX CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/host/*.cpp)

add_library(clscatter STATIC ${CLS_HOST_C} ${CLS_HOST_CXX} ${CLS_EMBEDDED_C} ${CLS_ASSETS_C})
add_library(clscatter::clscatter ALIAS clscatter)
target_include_directories(clscatter
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/host ${CMAKE_CURRENT_SOURCE_DIR}/kernels)
target_compile_definitions(clscatter PRIVATE CL_TARGET_OPENCL_VERSION=120)
target_link_libraries(clscatter
  PUBLIC OpenCL::OpenCL Threads::Threads m
  PRIVATE OpenEXR::OpenEXR PNG::PNG nlohmann_json::nlohmann_json OpenVDB::openvdb Imath::Imath)
include(cmake/LinkInterface.cmake)  # what a C program linking the static library needs
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(clscatter PRIVATE -Wall -Wextra -Wno-unused-parameter)
endif()

# Sanitizers: set on the library as build-only usage requirements, so the CLI, the
# tests and the tools that link it are compiled and linked the same way.
if(CLS_SANITIZE OR CLS_FUZZ)
  set(CLS_SAN_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer
      -fno-sanitize-recover=undefined)
  if(CLS_FUZZ)
    if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang" OR NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
      message(FATAL_ERROR "CLS_FUZZ=ON needs clang (CC=clang CXX=clang++)")
    endif()
    target_compile_options(clscatter PRIVATE -fsanitize=fuzzer-no-link)  # coverage
  endif()
  target_compile_options(clscatter PUBLIC $<BUILD_INTERFACE:${CLS_SAN_FLAGS}>)
  target_link_options(clscatter PUBLIC $<BUILD_INTERFACE:${CLS_SAN_FLAGS}>)
  # The fuzz targets (tools/fuzz_TARGET.c: the glTF adapter, the PLY reader, the
  # phase-table CSV parser), and each one's body as a plain program,
  # fuzz_TARGET_replay, that replays files given on the command line. fuzz_csv
  # calls the library's private parser (host/io/io.h).
  foreach(target gltf ply csv)
    set(exes fuzz_${target}_replay)
    if(CLS_FUZZ)
      list(APPEND exes fuzz_${target})
    endif()
    foreach(exe IN LISTS exes)
      add_executable(${exe} tools/fuzz_${target}.c)
      target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/host
        ${CMAKE_CURRENT_SOURCE_DIR}/kernels)
      target_link_libraries(${exe} PRIVATE clscatter)
    endforeach()
    target_compile_definitions(fuzz_${target}_replay PRIVATE CLS_FUZZ_REPLAY_MAIN=1)
    if(CLS_FUZZ)
      target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
      target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    endif()
  endforeach()
endif()

# The command-line tool: a client of the public header only, like any other.
file(GLOB CLS_CLI_C CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.c)
add_executable(clscatter_cli ${CLS_CLI_C})
set_target_properties(clscatter_cli PROPERTIES OUTPUT_NAME clscatter)
target_link_libraries(clscatter_cli PRIVATE clscatter)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(clscatter_cli PRIVATE -Wall -Wextra -Wno-unused-parameter)
endif()

# The structure check (tools/check_layers.c): includes go down the layers of
# host/, and no .c file hides a declaration. CTest runs it as the test "layers".
add_executable(cls_check_layers tools/check_layers.c)

# The kernels' plain-C references (tests/reference/): the kernel tests check
# the kernels against them and cls_bench times the scattering pass's. No
# CMocka and no library, so the benchmark builds without the tests.
if(CLS_BUILD_TESTS OR CLS_BUILD_TOOLS)
  add_library(cls_reference STATIC tests/reference/reference.c)
  target_include_directories(cls_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tests/reference
                             ${CMAKE_CURRENT_SOURCE_DIR}/kernels)
  target_link_libraries(cls_reference PUBLIC m)
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(cls_reference PRIVATE -Wall -Wextra)
  endif()
  # The image reader of the tests and the benchmark (tests/oiio/): OpenImageIO,
  # through pkg-config (Debian 12's OpenImageIOConfig.cmake references the
  # command-line tools of a package we do not need, openimageio-tools).
  pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
  add_library(cls_image_read STATIC tests/oiio/image_read.cpp)
  target_include_directories(cls_image_read PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tests/oiio
                             PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/host)
  target_link_libraries(cls_image_read PUBLIC clscatter PRIVATE PkgConfig::OIIO)
endif()
if(CLS_BUILD_TOOLS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tools/bench.c)
  add_executable(cls_bench tools/bench.c tools/bench_e2e.c)
  target_link_libraries(cls_bench PRIVATE clscatter cls_reference cls_image_read)
  target_include_directories(cls_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/host
                             ${CMAKE_CURRENT_SOURCE_DIR}/kernels)
endif()
if(CLS_BUILD_TOOLS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tools/scene_bench.c)
  add_executable(cls_scene_bench tools/scene_bench.c)
  target_link_libraries(cls_scene_bench PRIVATE clscatter)
endif()

if(CLS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(GNUInstallDirs)
install(TARGETS clscatter clscatter_cli EXPORT clscatterTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES include/clscatter.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT clscatterTargets NAMESPACE clscatter::
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/clscatter)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/clscatterConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/clscatterConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/clscatter)
# 0.x: a minor release may change the API and the option structs' layout (a
# static library has no soname to guard it), so find_package(clscatter 0.1)
# takes 0.1.x only; SameMajorVersion would hand it 0.2 (or 0.0) as compatible.
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/clscatterConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/clscatterConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/clscatterConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/clscatter)
# OpenVDB ships no .pc file: its library and the ones it needs that have none
# (boost_iostreams) by name, the others (Imath, TBB, Blosc, zlib) through theirs.
list(APPEND CLS_PC_REQUIRES Imath tbb blosc zlib)
list(APPEND CLS_PC_LIBS -lopenvdb -lboost_iostreams)
include(cmake/PkgConfigFile.cmake)  # clscatter.pc, relocatable, with the full link line
