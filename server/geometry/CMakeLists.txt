nerfvins_add_library(geometry SOURCES lie.cc camera.cc PUBLIC_DEPS NerfVins::util Eigen3::Eigen)
nerfvins_add_test(geometry_lie_test SOURCES lie_test.cc DEPS NerfVins::geometry)
# The camera test cross-checks the models against OpenCV (projectPoints,
# fisheye::projectPoints, undistortPoints); the library itself is Eigen-only.
nerfvins_add_test(geometry_camera_test SOURCES camera_test.cc DEPS NerfVins::geometry opencv_calib3d)
