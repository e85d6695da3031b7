# The SDK is added first from the top level; here the plugins themselves.
nerfvins_add_subdirs(renderer_mesh renderer_keyframe renderer_nerf descriptor_opencv descriptor_xfeat testing)
