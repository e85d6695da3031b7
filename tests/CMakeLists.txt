nerfvins_add_subdirs(testkit integration e2e bench)
