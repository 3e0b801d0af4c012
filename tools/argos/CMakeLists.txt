# The ARGoS reference controller (tools/argos/README.md). Built against an installed ARGoS 3:
#   cmake -S tools/argos -B <dir> -DARGOS_PREFIX=<argos prefix> && cmake --build <dir>
cmake_minimum_required(VERSION 3.16)
project(chapar_argos_reference CXX)
set(CMAKE_CXX_STANDARD 17)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(ARGOS_PREFIX "" CACHE PATH "where ARGoS 3 is installed")
if(NOT EXISTS "${ARGOS_PREFIX}/include/argos3/core/control_interface/ci_controller.h")
  message(FATAL_ERROR "ARGOS_PREFIX=${ARGOS_PREFIX}: no ARGoS 3 headers there")
endif()
# ARGoS's headers include Lua's (its Lua controllers share the sensors' interfaces).
find_package(Lua REQUIRED)
add_library(chapar_reference MODULE reference.cpp)
target_include_directories(chapar_reference PRIVATE "${ARGOS_PREFIX}/include" ${LUA_INCLUDE_DIR})
target_link_directories(chapar_reference PRIVATE "${ARGOS_PREFIX}/lib/argos3")
target_link_libraries(chapar_reference PRIVATE argos3core_simulator argos3plugin_simulator_epuck
  argos3plugin_simulator_genericrobot)
