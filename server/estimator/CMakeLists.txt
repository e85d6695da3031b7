# Header-only interfaces the plugin host adapts plugins to.
add_library(nerfvins_estimator_interfaces INTERFACE)
add_library(NerfVins::estimator_interfaces ALIAS nerfvins_estimator_interfaces)
target_include_directories(nerfvins_estimator_interfaces INTERFACE $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(nerfvins_estimator_interfaces INTERFACE NerfVins::sdk opencv_core)

# The MSCKF library (issue 3) is added below.

# --- frontend ---
# Visual front end (issue 3): FeatureDatabase + KLT tracker. Owned by the
# frontend engineer; the filter library has its own block.
nerfvins_add_library(frontend
  SOURCES frontend/feature_database.cc frontend/klt_tracker.cc
  PUBLIC_DEPS NerfVins::sdk opencv_core opencv_imgproc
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

# --- estimator (MSCKF library, issue 3) ---
nerfvins_add_library(estimator
  SOURCES state.cc propagator.cc chi2.cc measurement.cc triangulation.cc feature_update.cc
    msckf_update.cc slam_features.cc map_update.cc initializer.cc zupt.cc options.cc estimator.cc
  PUBLIC_DEPS NerfVins::frontend NerfVins::sensor NerfVins::sdk Eigen3::Eigen opencv_core)
nerfvins_add_test(estimator_propagator_test SOURCES propagator_test.cc DEPS NerfVins::estimator)
nerfvins_add_test(estimator_chi2_test SOURCES chi2_test.cc DEPS NerfVins::estimator)
nerfvins_add_test(estimator_state_test SOURCES state_test.cc DEPS NerfVins::estimator)
nerfvins_add_test(estimator_measurement_test SOURCES measurement_test.cc DEPS NerfVins::estimator)
nerfvins_add_test(estimator_feature_update_test SOURCES feature_update_test.cc DEPS NerfVins::estimator)
nerfvins_add_test(estimator_triangulation_test SOURCES triangulation_test.cc DEPS NerfVins::estimator)
nerfvins_add_test(estimator_map_update_test SOURCES map_update_test.cc DEPS NerfVins::estimator)
nerfvins_add_test(estimator_msckf_update_test SOURCES msckf_update_test.cc DEPS NerfVins::estimator)
# Synthetic data (no images) shared by the estimator's tests and benchmarks.
nerfvins_add_library(estimator_synthetic SOURCES synthetic.cc PUBLIC_DEPS NerfVins::estimator)
nerfvins_add_test(estimator_options_test SOURCES options_test.cc DEPS NerfVins::estimator)
nerfvins_add_test(estimator_initializer_test SOURCES initializer_test.cc DEPS NerfVins::estimator)
nerfvins_add_test(estimator_test SOURCES estimator_test.cc DEPS NerfVins::estimator_synthetic
  TIMEOUT 600)
nerfvins_add_test(estimator_consistency_test SOURCES consistency_test.cc
  DEPS NerfVins::estimator_synthetic TIMEOUT 900)
nerfvins_add_test(estimator_consistency_long_test SOURCES consistency_test.cc
  DEPS NerfVins::estimator_synthetic LABELS unit slow TIMEOUT 3600)
if(TARGET estimator_consistency_long_test)
  target_compile_definitions(estimator_consistency_long_test PRIVATE NV_CONSISTENCY_SECONDS=60.0)
endif()
nerfvins_add_bench(estimator_bench SOURCES estimator_bench.cc DEPS NerfVins::estimator_synthetic)
# Real EuRoC images + IMU from ../shared (skips loudly without it).
nerfvins_add_test(estimator_euroc_static_test SOURCES euroc_static_test.cc
  DEPS NerfVins::estimator NerfVins::sensor opencv_imgcodecs LABELS integration)
# --- end estimator ---

# --- map matcher ---
# Descriptor matching + geometric checks of the map update (issue 4):
# NerfVins::matcher, pure OpenCV/Eigen (no plugins).
nerfvins_add_library(matcher
  SOURCES map/matcher.cc
  PUBLIC_DEPS NerfVins::estimator_interfaces NerfVins::sdk Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_calib3d)
nerfvins_add_test(estimator_map_matcher_test SOURCES map/matcher_test.cc DEPS NerfVins::matcher)
nerfvins_add_bench(bench_matcher SOURCES map/bench_matcher.cc DEPS NerfVins::matcher)
# --- end map matcher ---

# --- localizer ---
# The NeRF-VINS map worker (render beside, match: map/map_worker.h) and the
# Localizer (Estimator + MapWorker) that server/session opens for nerfvins-run
# and the service. The map measurement itself is the estimator's (map_update.h).
nerfvins_add_library(localizer
  SOURCES map/map_worker.cc localizer.cc
  PUBLIC_DEPS NerfVins::estimator NerfVins::matcher NerfVins::estimator_interfaces
  PRIVATE_DEPS opencv_imgproc opencv_dnn_superres)
nerfvins_add_test(estimator_localizer_test SOURCES localizer_test.cc
  DEPS NerfVins::localizer NerfVins::estimator_synthetic)
# --- end localizer ---
