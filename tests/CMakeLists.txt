find_library(CMOCKA_LIBRARY cmocka REQUIRED)
find_path(CMOCKA_INCLUDE_DIR cmocka.h REQUIRED)

# Shared test helpers (fixture contexts, tolerant comparisons, generated files;
# testutil_kernels.c: those of the kernel tests, test_k_*.c, which check the
# kernels against the references of cls_reference, defined above this folder).
add_library(cls_testutil STATIC testutil.c testutil_kernels.c)
target_include_directories(cls_testutil PUBLIC ${CMOCKA_INCLUDE_DIR}
  ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/host ${CMAKE_SOURCE_DIR}/kernels)
target_link_libraries(cls_testutil PUBLIC clscatter cls_reference cls_image_read ${CMOCKA_LIBRARY})
target_compile_definitions(cls_testutil PUBLIC
  CLS_TEST_TMPDIR="${CMAKE_CURRENT_BINARY_DIR}/tmp"
  CLS_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  CLS_CLI_PATH="$<TARGET_FILE:clscatter_cli>")

file(GLOB CLS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.c)
foreach(src IN LISTS CLS_TEST_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE cls_testutil)
  add_dependencies(${name} clscatter_cli)
  add_test(NAME ${name} COMMAND ${name})
  # tools/test.sh points POCL_CACHE_DIR at a fresh folder (pocl issues 434, 608).
  set_tests_properties(${name} PROPERTIES TIMEOUT 900)
  # Never the user's result cache (core/cache.h): none, so each test computes
  # what it checks; test_cache points it at folders of its own.
  set_property(TEST ${name} APPEND PROPERTY ENVIRONMENT "CLSCATTER_CACHE_DIR=")
endforeach()
# test_assets runs the shared glTF asset set when ../shared/assets exists; without it
# it exits 77 (skipped).
set_tests_properties(test_assets PROPERTIES SKIP_RETURN_CODE 77)
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
# Calls go down the layers and no .c file declares what a header should.
add_test(NAME layers COMMAND cls_check_layers ${CMAKE_SOURCE_DIR})

# The installed package, as a C-only program sees it (tests/check_consumer.cmake):
# install into a temporary prefix, build tests/consumer/ with find_package and
# with pkg-config alone, run it, and check its PNG (cls_check_png) is a bright
# cloud; find_package(clscatter 0.2) must be refused. Under CLS_SANITIZE the
# installed archive is instrumented, so the consumer is built with the same
# flags (and runs under the sanitizers); a CLS_FUZZ build is for the fuzzers.
if(NOT CLS_FUZZ)
  add_executable(cls_check_png check_png.c)
  target_link_libraries(cls_check_png PRIVATE cls_testutil)
  find_program(CLS_PKG_CONFIG NAMES pkg-config pkgconf REQUIRED)
  set(cls_consumer_flags "")
  if(CLS_SANITIZE)
    list(JOIN CLS_SAN_FLAGS " " cls_consumer_flags)
  endif()
  add_test(NAME consumer COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
    -DWORK=${CMAKE_CURRENT_BINARY_DIR}/tmp/consumer -DC_COMPILER=${CMAKE_C_COMPILER}
    -DCHECK_PNG=$<TARGET_FILE:cls_check_png> -DPKG_CONFIG=${CLS_PKG_CONFIG}
    -DVERSION=${PROJECT_VERSION} "-DC_FLAGS=${cls_consumer_flags}"
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_consumer.cmake)
  set_tests_properties(consumer PROPERTIES TIMEOUT 900)
  set_property(TEST consumer APPEND PROPERTY ENVIRONMENT "CLSCATTER_CACHE_DIR=")  # as the others: ASan, loaded CI
endif()

# The trade's scoring functions (tools/trade.py --self-test) on synthetic images:
# only where the system python has numpy (tools/trade.sh installs it).
find_program(CLS_PYTHON3 NAMES python3 HINTS /usr/bin)
if(CLS_PYTHON3)
  execute_process(COMMAND ${CLS_PYTHON3} -c "import numpy" RESULT_VARIABLE cls_numpy_rc
                  OUTPUT_QUIET ERROR_QUIET)
  if(cls_numpy_rc EQUAL 0)
    add_test(NAME trade_selftest
             COMMAND ${CLS_PYTHON3} ${CMAKE_SOURCE_DIR}/tools/trade.py --self-test)
  endif()
endif()
