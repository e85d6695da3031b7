nerfvins_add_subdirs(util geometry sensor estimator plugin_host service)
