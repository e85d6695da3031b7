# Issue 17: the security probes against the real nerfvins-server on loopback
# (tests/security/security_test.cc). The executable is named service_*_test so
# that tools/scripts/ci_sanitizers.sh runs it under ASan and TSan with the
# other service tests; label integration (not slow): `ctest -LE slow` runs it.
find_package(ZLIB REQUIRED)  # the PNG decompression bomb of finding 2

nerfvins_add_test(service_security_test SOURCES security_test.cc security_util.cc
  DEPS NerfVins::service_testing NerfVins::proto nerfvins_service_process_util
    nerfvins_service_test_protos gRPC::grpc++ ZLIB::ZLIB opencv_imgcodecs
  LABELS integration TIMEOUT 600)
if(TARGET service_security_test)
  add_dependencies(service_security_test nerfvins-server nerfvins-client)
  if(TARGET nerfvins_testing_plugins)
    add_dependencies(service_security_test nerfvins_testing_plugins)
  endif()
endif()

# The real Docker deployment (docker/docker-compose.yml with its secure
# defaults), label slow: tools/scripts/docker_test.sh; skips loudly without a
# Docker daemon.
if(NERFVINS_BUILD_TESTS)
  add_test(NAME docker_compose_deployment
    COMMAND ${PROJECT_SOURCE_DIR}/tools/scripts/docker_test.sh --skip-code 77)
  set_tests_properties(docker_compose_deployment PROPERTIES LABELS "slow;docker" TIMEOUT 7200
    SKIP_RETURN_CODE 77)
endif()
