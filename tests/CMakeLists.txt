# Unit tests mirror the sources: tests/core for src/dvs, tests/<plugin> for each plugin,
# tests/cli for command-line and scenario regressions (shell scripts). One gtest executable per folder.
find_package(GTest REQUIRED)
include(GoogleTest)

# The paths the tests need (test_paths.hpp), in one small source written here rather than as
# compile definitions, so that every other test source compiles the same in any clone.
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/test_paths.cpp CONTENT
"#include \"test_paths.hpp\"
const char* dvs::test::sourceDirForTests() { return \"${PROJECT_SOURCE_DIR}\"; }
const char* dvs::test::binaryDir() { return \"${PROJECT_BINARY_DIR}\"; }
const char* dvs::test::dvsExe() { return \"$<TARGET_FILE:dvs>\"; }
")
add_library(dvs_test_paths STATIC ${CMAKE_CURRENT_BINARY_DIR}/test_paths.cpp)
target_include_directories(dvs_test_paths PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

add_library(dvs_test_support INTERFACE)
target_include_directories(dvs_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dvs_test_support INTERFACE dvs_test_paths)

function(dvs_test_folder folder)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  set(exe dvs_${folder}_tests)
  add_executable(${exe} ${srcs})
  target_link_libraries(${exe} PRIVATE dvs_core dvs_test_support GTest::gtest_main ${ARGN})
  add_dependencies(${exe} dvs)
  gtest_discover_tests(${exe} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endfunction()

dvs_test_folder(core)
if(TARGET dvs_apriltag)
  dvs_test_folder(apriltag dvs_apriltag)
endif()
if(TARGET dvs_mujoco)
  dvs_test_folder(mujoco dvs_mujoco $<$<TARGET_EXISTS:dvs_apriltag>:dvs_apriltag>)
endif()
if(TARGET dvs_visp)
  dvs_test_folder(visp dvs_visp)
endif()
if(TARGET dvs_torch)
  dvs_test_folder(torch dvs_torch)
endif()
dvs_test_folder(app)

# Command-line regressions written as shell scripts: tests/cli/*.sh, each run with the dvs
# binary and a scratch folder; exit 0 passes, 77 skips.
file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
foreach(t ${cli_tests})
  get_filename_component(n ${t} NAME_WE)
  add_test(NAME cli.${n} COMMAND bash ${t} $<TARGET_FILE:dvs> ${CMAKE_CURRENT_BINARY_DIR}/cli_scratch/${n} ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli.${n} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900)
endforeach()
