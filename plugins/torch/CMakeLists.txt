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
# the library the tests (and a user's program) link
add_library(dvs_torch STATIC src/torch_net.cpp)
set_target_properties(dvs_torch PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(dvs_torch PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dvs_torch PUBLIC dvs_core PRIVATE ${TORCH_LIBRARIES})
# The same as a module that the dvs tool opens on the first network it trains
# (src/app/torch_module.cpp): linked into dvs, libtorch's loading and start-up took 0.4 s of
# CPU of every dvs command, --help included.
add_library(dvs_torch_module MODULE src/torch_module.cpp)
set_target_properties(dvs_torch_module PROPERTIES OUTPUT_NAME durablevs_torch)
target_link_libraries(dvs_torch_module PRIVATE dvs_torch)
install(TARGETS dvs_torch_module LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/durablevs)
