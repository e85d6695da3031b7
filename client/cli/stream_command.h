// The `stream` subcommand of nerfvins-client (see stream.h).
#pragma once

#include <CLI/CLI.hpp>

namespace nerfvins::client {

/// Registers `stream` on `app`; when it runs, its exit code is stored in *exit_code.
void AddStreamCommand(CLI::App& app, int* exit_code);

}  // namespace nerfvins::client
