// The `loadtest` subcommand of nerfvins-client (see client/loadtest/loadtest.h).
#pragma once

#include <CLI/CLI.hpp>

namespace nerfvins::client {

/// Registers `loadtest` on `app`; when it runs, its exit code is stored in
/// *exit_code (0 = the test ran, 1 = it could not run, 2 = bad arguments).
void AddLoadtestCommand(CLI::App& app, int* exit_code);

}  // namespace nerfvins::client
