// Process exit codes of the `pointmark` client and the one mapping from gRPC
// status codes to them. The table is part of the CLI contract (docs/client.md,
// `pointmark --help`): scripts branch on these numbers, so never renumber.
#pragma once

#include <string>
#include <string_view>

#include <grpcpp/support/status.h>

namespace pointmark::client {

enum class ExitCode : int {
  kOk = 0,        // success; `verify`, `identify`, `trace`: watermark present
  kNegative = 1,  // the check ran and said no: `verify`, `identify`, `trace` absent, `audit verify`
                  // found a bad entry, `claims check` found a changed report, `health` not
                  // SERVING
  kUsage = 2,     // bad command line or inconsistent options
  kInput = 3,     // local file unreadable/unwritable, bad config file, or the server
                  // rejected the request (INVALID_ARGUMENT, FAILED_PRECONDITION,
                  // OUT_OF_RANGE, ALREADY_EXISTS)
  kAuth = 4,      // UNAUTHENTICATED, PERMISSION_DENIED
  kServer = 5,    // unreachable server, deadline, INTERNAL and every other code
  kNotFound = 6,  // NOT_FOUND: no such asset, claim, key, token or health service
  kInterrupted = 130  // SIGINT/SIGTERM: the call was cancelled, nothing was written
};

inline int ToInt(ExitCode code) { return static_cast<int>(code); }

// The exit code a failed RPC with `code` maps to (never kOk).
ExitCode ExitCodeFor(grpc::StatusCode code);

// Canonical upper-case name, e.g. "PERMISSION_DENIED".
std::string_view StatusCodeName(grpc::StatusCode code);

// Prints "pointmark: <what>: <CODE>: <server message>" to stderr and returns
// the mapped exit code. `server` is named in the hint shown for UNAVAILABLE.
int ReportRpcError(std::string_view what, const grpc::Status& status, std::string_view server);

// Prints "pointmark: <message>" to stderr and returns `code`.
int ReportError(ExitCode code, std::string_view message);

// The exit-code table as shown at the end of `--help`.
std::string ExitCodeHelp();

}  // namespace pointmark::client
