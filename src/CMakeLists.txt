# The core library: Eigen, NLopt, JSON/YAML readers. No ViSP, MuJoCo or AprilTag here.
file(GLOB DVS_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dvs/*.cpp)
add_library(dvs_core STATIC ${DVS_CORE_SOURCES})
target_include_directories(dvs_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dvs_core PUBLIC Eigen3::Eigen NLopt::nlopt nlohmann_json::nlohmann_json yaml-cpp Threads::Threads)
