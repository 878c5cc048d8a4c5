# The core library: Eigen, NLopt, JSON/YAML readers. No ViSP, MuJoCo or AprilTag here.
# Public headers live in include/dvs/; internal ones (init, init_detail, lsq, yaml_util, fit)
# beside the sources in src/dvs/, reachable from inside this project only.
file(GLOB DVS_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dvs/*.cpp)
add_library(dvs_core ${DVS_CORE_SOURCES})
add_library(DurableVS::core ALIAS dvs_core)
set_target_properties(dvs_core PROPERTIES EXPORT_NAME core OUTPUT_NAME durablevs_core)
target_include_directories(dvs_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                           $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(dvs_core PUBLIC Eigen3::Eigen NLopt::nlopt nlohmann_json::nlohmann_json yaml-cpp Threads::Threads)
install(TARGETS dvs_core EXPORT DurableVSTargets)
