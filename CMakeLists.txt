cmake_minimum_required(VERSION 3.18)
project(DurableVS VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DVS_WITH_MUJOCO "Build the MuJoCo/OSMesa simulated world plugin" ON)
option(DVS_WITH_APRILTAG "Build the AprilTag detector plugin" ON)
option(DVS_WITH_VISP "Build the ViSP servo plugin" ON)
option(DVS_WITH_TORCH "Build the libtorch plugin (the paper's neural baselines NN1-NN4)" ON)
option(DVS_BUILD_TESTS "Build the test suite" ON)
option(DVS_BUILD_EXAMPLES "Build the examples (examples/)" ON)
option(BUILD_SHARED_LIBS "Build the core and the plugins as shared libraries" ON)

include(GNUInstallDirs)
# an installed dvs finds its libraries beside it, wherever the prefix is moved
file(RELATIVE_PATH _dvs_bin_to_lib "/${CMAKE_INSTALL_BINDIR}" "/${CMAKE_INSTALL_LIBDIR}")
set(CMAKE_INSTALL_RPATH "$ORIGIN/${_dvs_bin_to_lib}")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 QUIET)
if(NOT CLI11_FOUND)
  find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
endif()
find_package(Threads REQUIRED)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# Paths in the objects relative to the source tree (__FILE__ in the tests' messages, the debug
# information of the sanitizer build): the same source then compiles to the same object in any
# clone, and a compiler cache (scripts/build.sh uses ccache when it is installed) serves a fresh
# clone's build from an earlier one's.
add_compile_options(-ffile-prefix-map=${PROJECT_SOURCE_DIR}/=)

add_subdirectory(src)
add_subdirectory(plugins)
add_subdirectory(src/app)
add_subdirectory(benchmark)
if(DVS_BUILD_EXAMPLES AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/examples/CMakeLists.txt)
  add_subdirectory(examples)
endif()

# The package: find_package(DurableVS) gives DurableVS::core and one target per built plugin
# (DurableVS::visp, DurableVS::mujoco, DurableVS::apriltag); the shipped scenarios and robot
# tables go to share/durablevs/scenarios, where an installed dvs finds them.
include(CMakePackageConfigHelpers)
install(DIRECTORY include/dvs DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY scenarios/ DESTINATION ${CMAKE_INSTALL_DATADIR}/durablevs/scenarios)
install(EXPORT DurableVSTargets NAMESPACE DurableVS:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/DurableVS)
configure_package_config_file(cmake/DurableVSConfig.cmake.in ${PROJECT_BINARY_DIR}/DurableVSConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/DurableVS PATH_VARS CMAKE_INSTALL_DATADIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/DurableVSConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/DurableVSConfig.cmake ${PROJECT_BINARY_DIR}/DurableVSConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/DurableVS)

if(DVS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
