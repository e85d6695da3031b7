# The deployment of docker/: the nginx gRPC load balancer on loopback (two real
# nerfvins-server processes + /usr/sbin/nginx + `nerfvins-client loadtest`),
# the container's server config, and the compose files (docker-compose config).
# Skips loudly without nginx / docker-compose.
# (nerfvins_service_process_util: the subprocess helpers of tests/integration/service.)
if(NERFVINS_BUILD_TESTS)
  nerfvins_add_test(loadbalancer_test SOURCES loadbalancer_test.cc
    DEPS nerfvins_service_process_util NerfVins::client_loadtest_testdata NerfVins::client
         NerfVins::health_probe nlohmann_json::nlohmann_json
    LABELS integration TIMEOUT 300)
  if(TARGET loadbalancer_test)
    add_dependencies(loadbalancer_test nerfvins-server nerfvins-client)
    if(TARGET nerfvins_descriptor_orb)
      add_dependencies(loadbalancer_test nerfvins_descriptor_orb)
    endif()
  endif()
endif()

if(NERFVINS_BUILD_TESTS)
  add_test(NAME docker_compose_config COMMAND bash ${PROJECT_SOURCE_DIR}/docker/validate-compose.sh)
  set_tests_properties(docker_compose_config PROPERTIES LABELS integration SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
