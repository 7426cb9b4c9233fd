// Server reflection as third-party tools use it (issue 15): `buf curl` (npm
// @bufbuild/buf, installed by scripts/install-deps.sh) lists and calls the
// real server's methods with no local copy of any .proto. Regression: gRPC's
// default health service was listed by reflection without its descriptor, so
// `buf curl --list-methods` failed with "failed to find service named
// grpc.health.v1.Health in schema".
#include <gtest/gtest.h>

#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>

#include "server/roles.h"
#include "server_process.h"
#include "server_test_util.h"

namespace pointmark::server {
namespace {

using testing::RunCommand;
using testing::ServerProcess;
using testing::TempDir;

class ReflectionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string version;
    ASSERT_EQ(RunCommand("buf --version 2>&1", &version), 0)
        << "buf not found: scripts/install-deps.sh installs it (npm @bufbuild/buf)";
    server_ = std::make_unique<ServerProcess>(dir_.path() + "/data");
    ASSERT_FALSE(server_->Init().empty());
    ASSERT_TRUE(server_->Start());
  }

  // `buf curl ARGS` against the server (plaintext HTTP/2, the gRPC protocol).
  int Buf(const std::string& args, std::string* out) {
    return RunCommand("buf curl --protocol grpc --http2-prior-knowledge " + args + " 2>&1", out);
  }
  std::string Url(const std::string& method = "") const {
    return "http://" + server_->address() + (method.empty() ? "" : "/" + method);
  }

  TempDir dir_;
  std::unique_ptr<ServerProcess> server_;
};

// Oracle: the role table, which RolesTest pins to the .proto files.
TEST_F(ReflectionTest, BufCurlListsEveryMethodOfEveryServiceHealthIncluded) {
  std::string out;
  ASSERT_EQ(Buf("--list-methods " + Url(), &out), 0) << out;
  std::set<std::string> listed;
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) listed.insert(line);
  for (const RpcInfo& info : RpcTable()) {
    EXPECT_TRUE(listed.count(std::string(info.full_method).substr(1))) << info.full_method << "\n"
                                                                       << out;
  }
  EXPECT_TRUE(listed.count("grpc.health.v1.Health/Check")) << out;
  EXPECT_TRUE(listed.count("grpc.health.v1.Health/Watch")) << out;
  EXPECT_EQ(listed.size(), RpcTable().size() + 3) << "health's 2, reflection's 1\n" << out;
}

TEST_F(ReflectionTest, BufCurlCallsTheHealthCheckFromReflectionAlone) {
  std::string out;
  ASSERT_EQ(Buf(Url("grpc.health.v1.Health/Check"), &out), 0) << out;
  EXPECT_EQ(nlohmann::json::parse(out).value("status", ""), "SERVING") << out;
  // A pointmark service by name too: the server answers that it is serving.
  ASSERT_EQ(Buf("-d '{\"service\":\"pointmark.v1.WatermarkService\"}' " +
                    Url("grpc.health.v1.Health/Check"),
                &out),
            0)
      << out;
  EXPECT_EQ(nlohmann::json::parse(out).value("status", ""), "SERVING") << out;
}

// What `grpcurl describe` does: ask reflection for the file that defines a
// symbol. The answer must hold the health file's descriptor.
TEST_F(ReflectionTest, ReflectionDescribesTheHealthService) {
  std::string out;
  ASSERT_EQ(Buf("-d '{\"file_containing_symbol\":\"grpc.health.v1.Health\"}' " +
                    Url("grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo"),
                &out),
            0)
      << out;
  const nlohmann::json reply = nlohmann::json::parse(out);
  ASSERT_TRUE(reply.contains("fileDescriptorResponse")) << out;
  const auto& files = reply["fileDescriptorResponse"]["fileDescriptorProto"];
  ASSERT_FALSE(files.empty()) << out;
  // The descriptor is base64 in JSON; its bytes name the file and messages.
  std::string decoded;
  ASSERT_EQ(RunCommand("printf '%s' '" + files[0].get<std::string>() + "' | base64 -d", &decoded),
            0);
  EXPECT_NE(decoded.find("grpc/health/v1/health.proto"), std::string::npos);
  EXPECT_NE(decoded.find("HealthCheckRequest"), std::string::npos);
  EXPECT_NE(decoded.find("Watch"), std::string::npos);
}

}  // namespace
}  // namespace pointmark::server
