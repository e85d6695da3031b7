nerfvins_add_library(util SOURCES status.cc PUBLIC_DEPS Threads::Threads)
nerfvins_add_test(util_status_test SOURCES status_test.cc DEPS NerfVins::util)
