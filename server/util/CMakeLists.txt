nerfvins_add_library(util SOURCES status.cc yaml_reader.cc PUBLIC_DEPS Threads::Threads yaml-cpp Eigen3::Eigen)
nerfvins_add_test(util_status_test SOURCES status_test.cc DEPS NerfVins::util)
nerfvins_add_test(util_yaml_reader_test SOURCES yaml_reader_test.cc DEPS NerfVins::util)
