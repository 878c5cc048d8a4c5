# Unit tests mirror the sources: tests/core for src/dvs, tests/<plugin> for each plugin,
# tests/cli for command-line and scenario regressions (shell scripts). One gtest executable per folder.
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(dvs_test_support INTERFACE)
target_include_directories(dvs_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})

function(dvs_test_folder folder)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  set(exe dvs_${folder}_tests)
  add_executable(${exe} ${srcs})
  target_link_libraries(${exe} PRIVATE dvs_core dvs_test_support GTest::gtest_main ${ARGN})
  target_compile_definitions(${exe} PRIVATE DVS_BINARY_DIR="${PROJECT_BINARY_DIR}" DVS_EXE="$<TARGET_FILE:dvs>"
                             DVS_SOURCE_DIR_FOR_TESTS="${PROJECT_SOURCE_DIR}")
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
