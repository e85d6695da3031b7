nerfvins_add_library(geometry SOURCES lie.cc PUBLIC_DEPS NerfVins::util Eigen3::Eigen)
nerfvins_add_test(geometry_lie_test SOURCES lie_test.cc DEPS NerfVins::geometry)
