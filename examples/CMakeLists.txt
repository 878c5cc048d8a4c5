# Examples, one idea each. Built inside the project, and also on their own against an
# installed DurableVS (tests/cli/package_consumer.sh does that):
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=/your/prefix
cmake_minimum_required(VERSION 3.18)
if(NOT TARGET DurableVS::core)
  project(DurableVSExamples LANGUAGES CXX)
  set(CMAKE_CXX_STANDARD 17)
  find_package(DurableVS REQUIRED OPTIONAL_COMPONENTS visp mujoco)
endif()

add_executable(learn_and_evaluate learn_and_evaluate.cpp)
target_link_libraries(learn_and_evaluate PRIVATE DurableVS::core)

add_executable(watch_and_refit watch_and_refit.cpp)
target_link_libraries(watch_and_refit PRIVATE DurableVS::core)

add_executable(durable_live durable_live.cpp)
target_link_libraries(durable_live PRIVATE DurableVS::core)

if(TARGET DurableVS::visp)
  add_executable(servo_with_visp servo_with_visp.cpp)
  target_link_libraries(servo_with_visp PRIVATE DurableVS::visp)
endif()
if(TARGET DurableVS::mujoco)
  add_executable(mujoco_test_bench mujoco_test_bench.cpp)
  target_link_libraries(mujoco_test_bench PRIVATE DurableVS::mujoco)
endif()
