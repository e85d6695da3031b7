# Header-only interfaces the plugin host adapts plugins to.
add_library(nerfvins_estimator_interfaces INTERFACE)
add_library(NerfVins::estimator_interfaces ALIAS nerfvins_estimator_interfaces)
target_include_directories(nerfvins_estimator_interfaces INTERFACE $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(nerfvins_estimator_interfaces INTERFACE NerfVins::geometry opencv_core)

# The MSCKF library (issue 3) is added below.

# --- frontend ---
# Visual front end (issue 3): FeatureDatabase + KLT tracker. Owned by the
# frontend engineer; the filter library has its own block.
nerfvins_add_library(frontend
  SOURCES frontend/feature_database.cc frontend/klt_tracker.cc
  PUBLIC_DEPS NerfVins::geometry opencv_core opencv_imgproc
  PRIVATE_DEPS opencv_video opencv_features2d opencv_calib3d)
nerfvins_add_test(frontend_feature_database_test
  SOURCES frontend/feature_database_test.cc
  DEPS NerfVins::frontend Threads::Threads)
nerfvins_add_test(frontend_klt_tracker_test
  SOURCES frontend/klt_tracker_test.cc frontend/synthetic_images.cc
  DEPS NerfVins::frontend opencv_imgcodecs opencv_video)
nerfvins_add_bench(frontend_bench_tracker
  SOURCES frontend/bench_tracker.cc frontend/synthetic_images.cc
  DEPS NerfVins::frontend NerfVins::testkit opencv_imgcodecs)
# --- end frontend ---

# --- map matcher ---
# Descriptor matching + geometric checks of the map update (issue 4):
# NerfVins::matcher, pure OpenCV/Eigen (no plugins).
nerfvins_add_library(matcher
  SOURCES map/matcher.cc
  PUBLIC_DEPS NerfVins::estimator_interfaces NerfVins::geometry Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_calib3d)
nerfvins_add_test(estimator_map_matcher_test SOURCES map/matcher_test.cc DEPS NerfVins::matcher)
nerfvins_add_bench(bench_matcher SOURCES map/bench_matcher.cc DEPS NerfVins::matcher)
# --- end map matcher ---
