// Test data for the load test and the deployment tests: writes the
// deterministic synthetic stream of server/service/testing (a device at rest
// before a textured plane) as an ASL dataset folder with the simulator's
// layout (mav0/{imu0,cam0,state_groundtruth_estimate0}, kalibr_imucam_chain.yaml,
// kalibr_imu_chain.yaml), so `nerfvins-client loadtest --dataset DIR` reads it.
#pragma once

#include <string>

#include "nerfvins/sdk/status.h"
#include "server/service/testing/synthetic_stream.h"

namespace nerfvins::client::loadtest {

/// Writes the stream of `options` under `dir` (created). PNG frames.
Status WriteSyntheticAslDataset(const std::string& dir,
                                const service::testing::SyntheticStreamOptions& options);

}  // namespace nerfvins::client::loadtest
