# e2e tests: one sub-folder per area, each with its own CMakeLists.txt
# (added automatically; label `e2e`).
file(GLOB _nv_children RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
set(_nv_dirs)
foreach(_c ${_nv_children})
  if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${_c})
    list(APPEND _nv_dirs ${_c})
  endif()
endforeach()
list(SORT _nv_dirs)
nerfvins_add_subdirs(${_nv_dirs})
