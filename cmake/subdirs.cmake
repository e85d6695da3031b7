# nerfvins_add_subdirs(a b c): add each sub-folder that has a CMakeLists.txt.
macro(nerfvins_add_subdirs)
  foreach(_sub ${ARGN})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_sub}/CMakeLists.txt)
      add_subdirectory(${_sub})
    endif()
  endforeach()
endmacro()
