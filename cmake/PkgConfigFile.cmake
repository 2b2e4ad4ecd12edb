# clscatter.pc. The library is static only, so everything it links is on the
# public line: plain `pkg-config --libs clscatter` (no --static) links a C
# program. A dependency that ships a .pc file goes into CLS_PC_REQUIRES, one
# that does not into CLS_PC_LIBS (flags, in link order after -lclscatter);
# append to them before this file is included.
list(APPEND CLS_PC_REQUIRES OpenEXR libpng)
pkg_check_modules(CLS_PC_OPENCL QUIET OpenCL)
if(CLS_PC_OPENCL_FOUND)
  list(APPEND CLS_PC_REQUIRES OpenCL)
else()
  list(APPEND CLS_PC_LIBS -lOpenCL)
endif()
foreach(lib IN LISTS CLS_CXX_RUNTIME)  # cmake/LinkInterface.cmake
  list(APPEND CLS_PC_LIBS -l${lib})
endforeach()
list(APPEND CLS_PC_LIBS -lm)
# glibc 2.34 and later have the threads in libc (CMake's Threads then adds
# nothing) and keep an empty libpthread for older link lines.
if(CMAKE_THREAD_LIBS_INIT)
  list(APPEND CLS_PC_LIBS ${CMAKE_THREAD_LIBS_INIT})
else()
  list(APPEND CLS_PC_LIBS -lpthread)
endif()
list(REMOVE_DUPLICATES CLS_PC_LIBS)
list(JOIN CLS_PC_REQUIRES " " CLS_PC_REQUIRES_LINE)
list(JOIN CLS_PC_LIBS " " CLS_PC_LIBS_LINE)

# Relocatable: the prefix is found from the .pc file's own folder
# (${pcfiledir}), so `cmake --install BUILD --prefix P` gives a file that points
# into P, wherever P is and wherever the tree is moved later.
set(CLS_PC_DIR ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
if(IS_ABSOLUTE "${CLS_PC_DIR}")
  set(CLS_PC_PREFIX "${CMAKE_INSTALL_PREFIX}")
else()
  file(RELATIVE_PATH cls_pc_up "/${CLS_PC_DIR}" "/")
  string(REGEX REPLACE "/$" "" cls_pc_up "${cls_pc_up}")
  set(CLS_PC_PREFIX "\${pcfiledir}/${cls_pc_up}")
endif()
foreach(dir LIBDIR INCLUDEDIR)
  if(IS_ABSOLUTE "${CMAKE_INSTALL_${dir}}")
    set(CLS_PC_${dir} "${CMAKE_INSTALL_${dir}}")
  else()
    set(CLS_PC_${dir} "\${prefix}/${CMAKE_INSTALL_${dir}}")
  endif()
endforeach()
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/cmake/clscatter.pc.in
  ${CMAKE_CURRENT_BINARY_DIR}/clscatter.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/clscatter.pc DESTINATION ${CLS_PC_DIR})
