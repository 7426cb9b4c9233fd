// How subcommands plug into main: each Add*Commands() registers CLI11
// subcommands whose parse callback stores the action to run in `*chosen`.
// main runs that action once parsing succeeded and the connection is open,
// and exits with the code it returns (see exit_code.h).
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

#include "client/channel.h"

namespace pointmark::client {

using Command = std::function<int(const Connection&)>;

void AddWatermarkCommands(CLI::App& app, Command* chosen);  // embed, verify, identify, trace
void AddAdminCommands(CLI::App& app, Command* chosen);  // assets, keys, tokens, claims, audit, gc
void AddHealthCommand(CLI::App& app, Command* chosen);  // health

}  // namespace pointmark::client
