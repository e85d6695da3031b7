# nerfvins-sim: the dataset simulator (issue 2).
#   nerfvins_sim             library: spline, IMU synthesis, scene, RunSim, texture stats
#   nerfvins-sim             thin CLI over RunSim
#   nerfvins-sim-texture-stats  FAST / ORB / KLT measurements of a dataset
nerfvins_add_library(sim
  SOURCES se3_spline.cc imu_synth.cc texture.cc ar_table_scene.cc realism.cc camera_model.cc sim.cc
          compare.cc texture_stats.cc
  PUBLIC_DEPS NerfVins::sdk NerfVins::sensor opencv_core
  PRIVATE_DEPS NerfVins::plugin_host opencv_imgproc opencv_imgcodecs opencv_features2d
               opencv_video Threads::Threads)

nerfvins_add_executable(nerfvins-sim SOURCES main.cc DEPS NerfVins::sim CLI11::CLI11)
nerfvins_add_executable(nerfvins-sim-texture-stats
  SOURCES texture_stats_main.cc DEPS NerfVins::sim CLI11::CLI11)

# The renderer plugin the simulator loads at run time.
set(_sim_runtime_deps)
if(TARGET nerfvins_renderer_mesh)
  list(APPEND _sim_runtime_deps nerfvins_renderer_mesh)
  add_dependencies(nerfvins-sim nerfvins_renderer_mesh)
endif()

nerfvins_add_test(sim_spline_test SOURCES se3_spline_test.cc DEPS NerfVins::sim)
nerfvins_add_test(sim_imu_test SOURCES imu_synth_test.cc DEPS NerfVins::sim)
nerfvins_add_test(sim_camera_model_test SOURCES camera_model_test.cc DEPS NerfVins::sim)
nerfvins_add_test(sim_realism_unit_test SOURCES realism_test.cc DEPS NerfVins::sim)
nerfvins_add_test(sim_scene_test SOURCES ar_table_scene_test.cc DEPS NerfVins::sim yaml-cpp
  opencv_imgcodecs)
# Renders through the mesh renderer plugin.
nerfvins_add_test(sim_test SOURCES sim_test.cc
  DEPS NerfVins::sim NerfVins::plugin_host opencv_imgcodecs opencv_imgproc
  LABELS integration)
if(TARGET sim_test AND _sim_runtime_deps)
  add_dependencies(sim_test ${_sim_runtime_deps})
endif()
# Realism: clean = the base commit's output (tools/sim/testdata), d455 / phone
# determinism and truth files; renders through the mesh renderer plugin.
nerfvins_add_test(sim_realism_test SOURCES sim_realism_test.cc
  DEPS NerfVins::sim NerfVins::plugin_host opencv_imgcodecs
  LABELS integration TIMEOUT 900)
if(TARGET sim_realism_test AND _sim_runtime_deps)
  add_dependencies(sim_realism_test ${_sim_runtime_deps} nerfvins-sim)
endif()

nerfvins_add_bench(sim_bench SOURCES sim_bench.cc DEPS NerfVins::sim)
if(TARGET sim_bench AND _sim_runtime_deps)
  add_dependencies(sim_bench ${_sim_runtime_deps})
endif()
