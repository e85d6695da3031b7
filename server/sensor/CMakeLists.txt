nerfvins_add_library(sensor
  SOURCES text_io.cc kalibr_io.cc asl_io.cc tum_io.cc initial_state.cc
  PUBLIC_DEPS NerfVins::sdk
  PRIVATE_DEPS yaml-cpp)
nerfvins_add_test(sensor_kalibr_io_test SOURCES kalibr_io_test.cc DEPS NerfVins::sensor)
nerfvins_add_test(sensor_asl_io_test SOURCES asl_io_test.cc DEPS NerfVins::sensor)
nerfvins_add_test(sensor_tum_io_test SOURCES tum_io_test.cc DEPS NerfVins::sensor)
nerfvins_add_test(sensor_initial_state_test SOURCES initial_state_test.cc DEPS NerfVins::sensor)
