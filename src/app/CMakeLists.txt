# The dvs command-line tool. Each command lives in its own cmd_*.cpp and registers itself.
file(GLOB DVS_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(dvs ${DVS_APP_SOURCES})
target_link_libraries(dvs PRIVATE dvs_core)
if(CLI11_FOUND)
  target_link_libraries(dvs PRIVATE CLI11::CLI11)
else()
  target_include_directories(dvs PRIVATE ${CLI11_INCLUDE_DIR})
endif()
foreach(p dvs_apriltag dvs_mujoco dvs_visp)
  if(TARGET ${p})
    string(TOUPPER ${p} P)
    target_link_libraries(dvs PRIVATE ${p})
    target_compile_definitions(dvs PRIVATE ${P}_ENABLED=1)
  endif()
endforeach()
# The torch plugin is not linked: dvs opens its module on the first network it trains
# (torch_module.cpp), in the build tree where it was built, or installed beside the libraries.
if(TARGET dvs_torch_module)
  add_dependencies(dvs dvs_torch_module)
  target_include_directories(dvs PRIVATE $<TARGET_PROPERTY:dvs_torch,INTERFACE_INCLUDE_DIRECTORIES>)
  target_compile_definitions(dvs PRIVATE DVS_TORCH_ENABLED=1
    DVS_TORCH_MODULE_BUILT="$<TARGET_FILE:dvs_torch_module>"
    DVS_TORCH_MODULE_INSTALLED="${_dvs_bin_to_lib}/durablevs/$<TARGET_FILE_NAME:dvs_torch_module>")
  target_link_libraries(dvs PRIVATE ${CMAKE_DL_LIBS})
endif()
find_package(benchmark QUIET)
if(benchmark_FOUND)
  target_link_libraries(dvs PRIVATE benchmark::benchmark)
  target_compile_definitions(dvs PRIVATE DVS_HAVE_BENCHMARK=1)
endif()
# report.cpp (dvs run's HTML report) draws camera views with OpenCV.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
target_link_libraries(dvs PRIVATE ${OpenCV_LIBS})
target_include_directories(dvs SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
# the tool lands at build/dvs
set_target_properties(dvs PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
install(TARGETS dvs RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
