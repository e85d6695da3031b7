# The `loadtest` subcommand of nerfvins-client (client/loadtest/), on the client library:
#   loadtest.h, loadtest.cc   the runner: sessions, the open-loop schedule, latency, find-max
#   dataset.cc                LoadDataset: an ASL folder + Kalibr calibration, frames encoded once
#   report.cc                 statistics, the real-time criterion, the table and the JSON
#   command.h, command.cc     the CLI11 subcommand (AddLoadtestCommand, used by cli/main.cc)
#   testdata.h, testdata.cc   the synthetic stream as an ASL folder (tests only)
# Libraries:
#   NerfVins::client_loadtest           RunLoadTest / RunFindMax / LoadDataset + AddLoadtestCommand
#   NerfVins::client_loadtest_testdata  the synthetic stream as an ASL folder (tests only)
nerfvins_add_library(client_loadtest
  SOURCES loadtest.cc dataset.cc report.cc command.cc
  PUBLIC_DEPS NerfVins::client NerfVins::sensor NerfVins::sdk CLI11::CLI11
  PRIVATE_DEPS NerfVins::proto NerfVins::service_convert nlohmann_json::nlohmann_json
               opencv_core opencv_imgproc opencv_imgcodecs Threads::Threads)
target_link_libraries(nerfvins-client PRIVATE NerfVins::client_loadtest)

if(NERFVINS_BUILD_TESTS)
  nerfvins_add_library(client_loadtest_testdata
    SOURCES testdata.cc
    PUBLIC_DEPS NerfVins::service_testing NerfVins::sensor NerfVins::sdk
    PRIVATE_DEPS opencv_imgcodecs)

  # Statistics, the real-time criterion, find-max, the schedule, the dataset, the JSON.
  nerfvins_add_test(client_loadtest_test SOURCES loadtest_test.cc
    DEPS NerfVins::client_loadtest NerfVins::client_loadtest_testdata nlohmann_json::nlohmann_json
    LABELS unit)
  # Short open-loop runs against an in-process server on loopback.
  nerfvins_add_test(client_loadtest_integration_test SOURCES integration_test.cc
    DEPS NerfVins::client_loadtest NerfVins::client_loadtest_testdata NerfVins::service
         nlohmann_json::nlohmann_json
    LABELS integration TIMEOUT 240)
endif()
