# The CTest test "consumer": the installed package as a C-only program sees it.
#   cmake -DBUILD_DIR= -DSOURCE_DIR= -DWORK= -DC_COMPILER= -DCHECK_PNG=
#         -DPKG_CONFIG= -DVERSION= [-DC_FLAGS=] -P check_consumer.cmake
# (C_FLAGS: compile and link flags for the consumer, the sanitizers' of a
# CLS_SANITIZE build.)
# 1. The usage examples of include/clscatter.h and README.md are in
#    tests/consumer/consumer.c (each statement, in order), so they compile.
# 2. `cmake --install BUILD_DIR --prefix WORK/prefix`; clscatter --version.
# 3. tests/consumer/ (project(... C), find_package(clscatter 0.1)) configures,
#    builds and runs: cloud.png, a small render with the library's defaults,
#    must show a bright cloud (cls_check_png), which needs the PNG exposure
#    default; find_package(clscatter 0.2) must be refused.
# 4. The prefix is moved, and consumer.c is compiled with the C compiler and
#    `pkg-config --cflags --libs clscatter` alone, run and checked again.
cmake_minimum_required(VERSION 3.20)
set(SIZE 48 32 2)          # consumer WIDTH HEIGHT PASSES
set(MIN_LUMINANCE 0.45)    # mean over the cloud's pixels: see below

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err
                  ${RUN_EXTRA})
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${ARGN}\n${out}\n${err}")
  endif()
  set(RUN_OUT "${out}" PARENT_SCOPE)
endfunction()

# ---- 1. the examples are the consumer's code
function(statements text out_var)
  string(REGEX REPLACE "/\\*[^*]*\\*+([^/*][^*]*\\*+)*/" " " text "${text}")
  string(REGEX REPLACE "//[^\n]*" " " text "${text}")
  string(REGEX REPLACE "(^|\n)(#[^\n]*)" "\\1\\2;" text "${text}")  # #include ...
  string(REGEX REPLACE "[ \t\r\n]+" " " text "${text}")
  string(REPLACE ";" "\n" text "${text}")  # CMake lists are ';'-separated
  string(REGEX REPLACE "\n" ";" parts "${text}")
  set(list "")
  foreach(p IN LISTS parts)
    string(STRIP "${p}" p)
    if(p)
      list(APPEND list "${p}")
    endif()
  endforeach()
  set(${out_var} "${list}" PARENT_SCOPE)
endfunction()
file(READ ${SOURCE_DIR}/tests/consumer/consumer.c consumer)
string(REGEX REPLACE "/\\*[^*]*\\*+([^/*][^*]*\\*+)*/" " " consumer "${consumer}")
string(REGEX REPLACE "[ \t\r\n]+" " " consumer "${consumer}")
string(REPLACE ";" "," consumer "${consumer}")
file(READ ${SOURCE_DIR}/README.md readme)
string(REGEX MATCH "## Using the library\n+```c\n([^`]*)```" _ "${readme}")
set(readme_example "${CMAKE_MATCH_1}")
file(STRINGS ${SOURCE_DIR}/include/clscatter.h header_lines)
set(header_example "")
set(in 0)
foreach(line IN LISTS header_lines)
  if(line MATCHES "^ \\* Usage guide")
    set(in 1)
  elseif(line MATCHES "^ \\* Conventions")
    set(in 0)
  elseif(in AND line MATCHES "^ \\*   (.*)$")
    string(APPEND header_example "${CMAKE_MATCH_1}\n")
  endif()
endforeach()
foreach(doc readme header)
  statements("${${doc}_example}" stmts)
  list(LENGTH stmts n)
  if(n LESS 10)
    message(FATAL_ERROR "the usage example of the ${doc} was not found (${n} statements)")
  endif()
  set(rest "${consumer}")
  foreach(st IN LISTS stmts)
    string(REPLACE ";" "," st "${st}")
    string(FIND "${rest}" "${st}" at)
    if(at LESS 0)
      message(FATAL_ERROR "the ${doc}'s usage example has \"${st}\", which "
              "tests/consumer/consumer.c does not (after the statements before it)")
    endif()
    string(LENGTH "${st}" len)
    math(EXPR at "${at} + ${len}")
    string(SUBSTRING "${rest}" ${at} -1 rest)
  endforeach()
  message(STATUS "the ${doc}'s usage example: ${n} statements, all in consumer.c")
endforeach()

# ---- 2. install
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
set(prefix ${WORK}/prefix)
run("cmake --install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
file(GLOB_RECURSE pc_files ${prefix}/*/clscatter.pc)
list(LENGTH pc_files n)
if(NOT n EQUAL 1)
  message(FATAL_ERROR "expected one installed clscatter.pc, found: ${pc_files}")
endif()
file(READ ${pc_files} pc)
if(NOT pc MATCHES "(^|\n)prefix=\\\${pcfiledir}/")
  message(FATAL_ERROR "clscatter.pc does not find its prefix from its folder:\n${pc}")
endif()
file(RELATIVE_PATH pc_rel ${prefix} ${pc_files})
foreach(args "--version" "render;--version")
  run("clscatter ${args}" ${prefix}/bin/clscatter ${args})
  if(NOT RUN_OUT STREQUAL "clscatter ${VERSION}\n")
    message(FATAL_ERROR "clscatter ${args} printed \"${RUN_OUT}\", not \"clscatter ${VERSION}\"")
  endif()
endforeach()

# ---- 3. find_package, in a C-only project
run("configuring tests/consumer" ${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/consumer
    -B ${WORK}/cmake -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_C_COMPILER=${C_COMPILER}
    -DCMAKE_BUILD_TYPE=Release "-DCMAKE_C_FLAGS=${C_FLAGS}"
    "-DCMAKE_EXE_LINKER_FLAGS=${C_FLAGS}")
run("building tests/consumer" ${CMAKE_COMMAND} --build ${WORK}/cmake)
# At 48x32 and 2 passes the cloud's pixels average 0.63 at the default exposure
# 8, and 0.29 at exposure 1, the library's default before it was the tool's.
function(render_and_check exe dir)
  file(MAKE_DIRECTORY ${dir})
  set(RUN_EXTRA WORKING_DIRECTORY ${dir})
  run("${exe}" ${exe} ${SIZE})
  message(STATUS "${exe}: ${RUN_OUT}")
  run("checking ${dir}/cloud.png" ${CHECK_PNG} ${dir}/cloud.png ${MIN_LUMINANCE})
  message(STATUS "${RUN_OUT}")
endfunction()
render_and_check(${WORK}/cmake/consumer ${WORK}/run-cmake)

file(MAKE_DIRECTORY ${WORK}/newer)
file(WRITE ${WORK}/newer/CMakeLists.txt "cmake_minimum_required(VERSION 3.20)
project(newer C)
find_package(clscatter 0.2 REQUIRED)\n")
execute_process(COMMAND ${CMAKE_COMMAND} -S ${WORK}/newer -B ${WORK}/newer/build
                -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_C_COMPILER=${C_COMPILER}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "${VERSION}")
  message(FATAL_ERROR "find_package(clscatter 0.2) was not refused by version "
          "${VERSION} (rc ${rc}):\n${out}\n${err}")
endif()
message(STATUS "find_package(clscatter 0.2) refused, as it should be")

# ---- 4. pkg-config alone, from a prefix moved after installation
file(RENAME ${prefix} ${WORK}/moved)
get_filename_component(pc_dir ${WORK}/moved/${pc_rel} DIRECTORY)
set(ENV{PKG_CONFIG_PATH} ${pc_dir})
run("pkg-config" ${PKG_CONFIG} --cflags --libs clscatter)
string(STRIP "${RUN_OUT}" flags)
message(STATUS "pkg-config --cflags --libs clscatter: ${flags}")
if(NOT flags MATCHES "-I${WORK}/moved/")
  message(FATAL_ERROR "pkg-config's flags do not point into the moved prefix: ${flags}")
endif()
separate_arguments(flags UNIX_COMMAND "${C_FLAGS} ${flags}")
file(MAKE_DIRECTORY ${WORK}/pc)
run("cc consumer.c $(pkg-config --cflags --libs clscatter)" ${C_COMPILER}
    ${SOURCE_DIR}/tests/consumer/consumer.c ${flags} -o ${WORK}/pc/consumer)
render_and_check(${WORK}/pc/consumer ${WORK}/run-pc)
file(REMOVE_RECURSE ${WORK})
