# Header-only interfaces the plugin host adapts plugins to.
add_library(nerfvins_estimator_interfaces INTERFACE)
add_library(NerfVins::estimator_interfaces ALIAS nerfvins_estimator_interfaces)
target_include_directories(nerfvins_estimator_interfaces INTERFACE $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(nerfvins_estimator_interfaces INTERFACE NerfVins::geometry opencv_core)

# The MSCKF library (issue 3) is added below.
