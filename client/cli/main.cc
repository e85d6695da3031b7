// nerfvins-client: command-line client of nerfvins-server.
//
//   nerfvins-client stream --server ADDR --dataset DIR [...]
//
// Each subcommand lives in its own <name>_command.{h,cc} with an
// Add<Name>Command(app, &exit_code) registration; add new ones below.
#include <CLI/CLI.hpp>

#include "client/cli/stream_command.h"
#include "client/loadtest/command.h"

int main(int argc, char** argv) {
  CLI::App app{"nerfvins-client: stream sensor data to a nerfvins-server"};
  app.require_subcommand(1);
  int exit_code = 0;
  nerfvins::client::AddStreamCommand(app, &exit_code);
  nerfvins::client::AddLoadtestCommand(app, &exit_code);
  CLI11_PARSE(app, argc, argv);
  return exit_code;
}
