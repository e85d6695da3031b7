nerfvins_add_subdirs(testkit integration e2e bench)
nerfvins_add_subdirs(install)  # the installed package + out-of-tree plugin example (h13)
