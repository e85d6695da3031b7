# The client library and nerfvins-client (service issue).
