# dvs_torch: the paper's neural baselines (Table II, NN1-NN4) trained with libtorch, PyTorch's
# C++ API (Debian's libtorch-dev). Its header includes no torch header: the core evaluates a
# trained network (dvs/net.hpp) without it.
if(NOT DVS_WITH_TORCH)
  return()
endif()
find_package(Torch QUIET)
if(NOT Torch_FOUND)
  message(STATUS "libtorch not found: the torch plugin (neural baselines nn1-nn4) is not built")
  return()
endif()
add_library(dvs_torch STATIC src/torch_net.cpp)
target_include_directories(dvs_torch PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dvs_torch PUBLIC dvs_core PRIVATE ${TORCH_LIBRARIES})
