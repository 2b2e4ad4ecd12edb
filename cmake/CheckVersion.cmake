# The version lives in project(VERSION) and in include/clscatter.h
# (CLS_VERSION_MAJOR/MINOR/PATCH, from which CLS_VERSION is made): configuring
# fails when they disagree, so a release cannot ship a header that names
# another version than its package files.
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/include/clscatter.h cls_version_lines
     REGEX "^#define CLS_VERSION_(MAJOR|MINOR|PATCH) ")
foreach(part MAJOR MINOR PATCH)
  set(cls_header_${part} "")
  foreach(line IN LISTS cls_version_lines)
    if(line MATCHES "^#define CLS_VERSION_${part} +([0-9]+)$")
      set(cls_header_${part} ${CMAKE_MATCH_1})
    endif()
  endforeach()
endforeach()
set(cls_header_version "${cls_header_MAJOR}.${cls_header_MINOR}.${cls_header_PATCH}")
if(NOT cls_header_version STREQUAL PROJECT_VERSION)
  message(FATAL_ERROR "include/clscatter.h says version ${cls_header_version} "
          "(CLS_VERSION_MAJOR/MINOR/PATCH) but CMakeLists.txt's project() says "
          "${PROJECT_VERSION}: change both")
endif()
