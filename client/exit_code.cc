#include "client/exit_code.h"

#include <iostream>

namespace pointmark::client {

ExitCode ExitCodeFor(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK:  // A failed call never carries OK; treat as a server bug.
      return ExitCode::kServer;
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::OUT_OF_RANGE:
    case grpc::StatusCode::ALREADY_EXISTS:
      return ExitCode::kInput;
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED:
      return ExitCode::kAuth;
    case grpc::StatusCode::NOT_FOUND:
      return ExitCode::kNotFound;
    default:
      return ExitCode::kServer;
  }
}

std::string_view StatusCodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK:
      return "OK";
    case grpc::StatusCode::CANCELLED:
      return "CANCELLED";
    case grpc::StatusCode::UNKNOWN:
      return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT:
      return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND:
      return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS:
      return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED:
      return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION:
      return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED:
      return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE:
      return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED:
      return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL:
      return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE:
      return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS:
      return "DATA_LOSS";
    case grpc::StatusCode::UNAUTHENTICATED:
      return "UNAUTHENTICATED";
    default:
      return "UNKNOWN_CODE";
  }
}

int ReportRpcError(std::string_view what, const grpc::Status& status, std::string_view server) {
  std::cerr << "pointmark: " << what << ": " << StatusCodeName(status.error_code()) << ": "
            << status.error_message() << "\n";
  switch (status.error_code()) {
    case grpc::StatusCode::UNAVAILABLE:
      std::cerr << "pointmark: is pointmark-server running and reachable at " << server
                << "? (set --server, POINTMARK_SERVER or \"server\" in the config file)\n";
      break;
    case grpc::StatusCode::UNAUTHENTICATED:
      std::cerr << "pointmark: pass a token with --token, POINTMARK_TOKEN or \"token\" in the "
                   "config file\n";
      break;
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      std::cerr << "pointmark: raise --timeout for large clouds\n";
      break;
    default:
      break;
  }
  return ToInt(ExitCodeFor(status.error_code()));
}

int ReportError(ExitCode code, std::string_view message) {
  std::cerr << "pointmark: " << message << "\n";
  return ToInt(code);
}

std::string ExitCodeHelp() {
  return "Exit codes:\n"
         "  0    success (verify, identify, trace: watermark present; health: SERVING)\n"
         "  1    negative answer (verify, identify, trace: absent; audit verify: log broken;\n"
         "       claims check: the report was changed; health: not SERVING)\n"
         "  2    usage error (bad command line)\n"
         "  3    input error: unreadable/unwritable file, bad config, or INVALID_ARGUMENT,\n"
         "       FAILED_PRECONDITION, OUT_OF_RANGE, ALREADY_EXISTS from the server\n"
         "  4    UNAUTHENTICATED or PERMISSION_DENIED\n"
         "  5    server unreachable, DEADLINE_EXCEEDED, INTERNAL or any other error\n"
         "  6    NOT_FOUND\n"
         "  130  interrupted (SIGINT/SIGTERM); no output file is left behind\n";
}

}  // namespace pointmark::client
