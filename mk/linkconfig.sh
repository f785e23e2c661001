#!/bin/sh
# The build tree's link descriptions, so that a C project links libfeasctrl the usual way:
#
#   sh mk/linkconfig.sh BUILD ROBOT VERSION
#
# BUILD/lib/pkgconfig/feasctrl.pc           pkg-config --cflags --libs feasctrl
# BUILD/lib/cmake/feasctrl/feasctrlConfig.cmake (+ ConfigVersion)
#                                           find_package(feasctrl) -> feasctrl::feasctrl
# Both locate the tree from their own place (${pcfiledir}, CMAKE_CURRENT_LIST_DIR): the
# directory can be moved or copied whole. They link the static library (one object whose
# only globals are feasctrl_*, nothing to find at run time); CMake also offers the shared one.
set -eu
build=$1 robot=$2 version=$3
mkdir -p "$build/lib/pkgconfig" "$build/lib/cmake/feasctrl"

cat > "$build/lib/pkgconfig/feasctrl.pc.tmp" <<EOF
# Written by the build (mk/linkconfig.sh): libfeasctrl for robot '$robot'.
prefix=\${pcfiledir}/../..
libdir=\${prefix}/lib
includedir=\${prefix}/include
robot=$robot

Name: feasctrl
Description: feasctrl embedded feasibility controller for robot $robot
Version: $version
Cflags: -I\${includedir}
Libs: \${libdir}/libfeasctrl.a -lm
EOF
mv "$build/lib/pkgconfig/feasctrl.pc.tmp" "$build/lib/pkgconfig/feasctrl.pc"

cat > "$build/lib/cmake/feasctrl/feasctrlConfig.cmake.tmp" <<EOF
# Written by the build (mk/linkconfig.sh): libfeasctrl for robot '$robot'.
#   find_package(feasctrl REQUIRED)   # feasctrl_DIR or CMAKE_PREFIX_PATH = this build tree
#   target_link_libraries(app PRIVATE feasctrl::feasctrl)          # the static library
#   target_link_libraries(app PRIVATE feasctrl::feasctrl_shared)   # or the shared one
get_filename_component(_feasctrl_prefix "\${CMAKE_CURRENT_LIST_DIR}/../../.." ABSOLUTE)
set(feasctrl_ROBOT "$robot")
set(feasctrl_INCLUDE_DIRS "\${_feasctrl_prefix}/include")
if(NOT TARGET feasctrl::feasctrl)
  add_library(feasctrl::feasctrl STATIC IMPORTED)
  set_target_properties(feasctrl::feasctrl PROPERTIES
    IMPORTED_LOCATION "\${_feasctrl_prefix}/lib/libfeasctrl.a"
    IMPORTED_LINK_INTERFACE_LANGUAGES C
    INTERFACE_INCLUDE_DIRECTORIES "\${_feasctrl_prefix}/include"
    INTERFACE_LINK_LIBRARIES m)
endif()
if(NOT TARGET feasctrl::feasctrl_shared AND EXISTS "\${_feasctrl_prefix}/lib/libfeasctrl.so")
  add_library(feasctrl::feasctrl_shared SHARED IMPORTED)
  set_target_properties(feasctrl::feasctrl_shared PROPERTIES
    IMPORTED_LOCATION "\${_feasctrl_prefix}/lib/libfeasctrl.so"
    IMPORTED_SONAME "libfeasctrl-$robot.so.0"
    INTERFACE_INCLUDE_DIRECTORIES "\${_feasctrl_prefix}/include")
endif()
unset(_feasctrl_prefix)
EOF
mv "$build/lib/cmake/feasctrl/feasctrlConfig.cmake.tmp" "$build/lib/cmake/feasctrl/feasctrlConfig.cmake"

cat > "$build/lib/cmake/feasctrl/feasctrlConfigVersion.cmake" <<EOF
# Written by the build (mk/linkconfig.sh): a request for the same major.minor (and not newer) is compatible.
set(PACKAGE_VERSION "$version")
string(REGEX MATCH "^[0-9]+\\\\.[0-9]+" _have "$version")
string(REGEX MATCH "^[0-9]+\\\\.[0-9]+" _want "\${PACKAGE_FIND_VERSION}")
if(PACKAGE_FIND_VERSION VERSION_GREATER PACKAGE_VERSION OR (PACKAGE_FIND_VERSION AND NOT _have STREQUAL _want))
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
else()
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
  if(PACKAGE_FIND_VERSION STREQUAL PACKAGE_VERSION)
    set(PACKAGE_VERSION_EXACT TRUE)
  endif()
endif()
EOF
