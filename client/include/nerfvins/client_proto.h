// Raw-protobuf entry points of the client library, for callers that build
// their own nerfvins.v1.SessionOpen (see client.h for everything else).
#pragma once

#include <memory>

#include "nerfvins/client.h"
#include "nerfvins/v1/localization.pb.h"

namespace nerfvins::client {

/// The SessionOpen that Client::OpenSession(options) sends.
nerfvins::v1::SessionOpen BuildSessionOpen(const SessionOptions& options);

/// Opens a session with a caller-built SessionOpen.
Result<std::unique_ptr<Session>> OpenSession(Client& client, const nerfvins::v1::SessionOpen& open,
                                             SessionCallbacks callbacks = {},
                                             int imu_batch_size = 20,
                                             int receive_queue_capacity = 256);

}  // namespace nerfvins::client
