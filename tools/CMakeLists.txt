nerfvins_add_subdirs(sim eval run map health_probe paper_eval)
