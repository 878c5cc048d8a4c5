# Each plugin is one target linking the core plus its own dependency. A plugin whose
# dependency is missing is not built, and the commands that need it say so.
foreach(p apriltag mujoco visp torch)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${p}/CMakeLists.txt)
    add_subdirectory(${p})
  endif()
endforeach()
