# The library is static, and C++ inside (the glTF adapter on nlohmann/json, the
# image writer on OpenImageIO): a program that links it needs the C++ runtime.
# CMake links a C++-using static library with the C++ driver only when the
# consuming project enabled CXX; a project(x C) consumer is linked by the C
# driver, which leaves libstdc++ out ("DSO missing from command line"). So the
# link interface names the C++ runtime itself whenever the final link is not a
# C++ one: the libraries the C++ driver adds that the C driver does not
# (CMake's own record of the two toolchains; libstdc++ for GCC).
set(CLS_CXX_RUNTIME ${CMAKE_CXX_IMPLICIT_LINK_LIBRARIES})
if(CMAKE_C_IMPLICIT_LINK_LIBRARIES)
  list(REMOVE_ITEM CLS_CXX_RUNTIME ${CMAKE_C_IMPLICIT_LINK_LIBRARIES})
endif()
list(REMOVE_DUPLICATES CLS_CXX_RUNTIME)
foreach(lib IN LISTS CLS_CXX_RUNTIME)
  target_link_libraries(clscatter INTERFACE $<$<NOT:$<LINK_LANGUAGE:CXX>>:${lib}>)
endforeach()
