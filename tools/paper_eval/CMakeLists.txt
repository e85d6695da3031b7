# paper_eval (issue 7): the paper's Tables I-IV and figures on the simulated
# AR-table world, as one executable (nerfvins-paper-eval) over the tool
# libraries (sim, map, run, eval) and the plugin host.
if(NOT (TARGET nerfvins_sim AND TARGET nerfvins_map AND TARGET nerfvins_run AND TARGET nerfvins_eval))
  message(STATUS "paper_eval: needs the sim, map, run and eval tool libraries; skipped")
  return()
endif()

add_library(nerfvins_paper_eval STATIC paper_eval.cc report.cc reloc_baseline.cc util.cc)
target_include_directories(nerfvins_paper_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nerfvins_paper_eval
  PUBLIC NerfVins::sdk NerfVins::sensor
  PRIVATE NerfVins::sim NerfVins::map NerfVins::run NerfVins::eval NerfVins::plugin_host NerfVins::matcher
          nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs opencv_calib3d)
target_compile_definitions(nerfvins_paper_eval PRIVATE
  NERFVINS_PAPER_EVAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

nerfvins_add_executable(nerfvins-paper-eval SOURCES main.cc DEPS nerfvins_paper_eval CLI11::CLI11)

# The plugins it loads at run time (renderer_nerf only with --nerf-map: not forced).
set(_pe_plugins nerfvins_renderer_mesh nerfvins_renderer_keyframe
    nerfvins_descriptor_orb nerfvins_descriptor_akaze nerfvins_descriptor_brisk
    nerfvins_descriptor_kaze nerfvins_descriptor_sift nerfvins_descriptor_xfeat)
foreach(_p ${_pe_plugins})
  if(TARGET ${_p})
    add_dependencies(nerfvins-paper-eval ${_p})
  endif()
endforeach()

# Smoke test: the executable on a tiny configuration (--smoke), checking that
# the tables, figures and results.json exist and hold numbers.
nerfvins_add_test(paper_eval_smoke_test SOURCES paper_eval_smoke_test.cc
  DEPS nlohmann_json::nlohmann_json LABELS integration TIMEOUT 600)
if(TARGET paper_eval_smoke_test)
  add_dependencies(paper_eval_smoke_test nerfvins-paper-eval)
  target_compile_definitions(paper_eval_smoke_test PRIVATE
    NERFVINS_PAPER_EVAL_EXE="$<TARGET_FILE:nerfvins-paper-eval>")
endif()
