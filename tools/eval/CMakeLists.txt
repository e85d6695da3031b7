# tools/eval: trajectory evaluation (ATE / RPE / NEES / recall, plots) and the
# nerfvins-eval command line.
nerfvins_add_library(eval
  SOURCES eval.cc plot.cc run_eval.cc
  PUBLIC_DEPS NerfVins::sensor NerfVins::sdk nlohmann_json::nlohmann_json
              opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_imgcodecs)

nerfvins_add_executable(nerfvins-eval SOURCES main.cc DEPS NerfVins::eval CLI11::CLI11)

nerfvins_add_test(eval_test SOURCES eval_test.cc DEPS NerfVins::eval LABELS unit)
nerfvins_add_test(eval_plot_test SOURCES plot_test.cc DEPS NerfVins::eval opencv_imgcodecs
                  LABELS unit)
nerfvins_add_test(eval_cli_test SOURCES eval_cli_test.cc DEPS NerfVins::eval opencv_imgcodecs
                  LABELS unit)
if(TARGET eval_cli_test)
  add_dependencies(eval_cli_test nerfvins-eval)
  target_compile_definitions(eval_cli_test PRIVATE
    NERFVINS_EVAL_EXE="$<TARGET_FILE:nerfvins-eval>")
endif()
