nerfvins_add_subdirs(sensor estimator plugin_host session service)
