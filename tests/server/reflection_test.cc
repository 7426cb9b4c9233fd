// Server reflection as third-party tools use it (issue 15): `buf curl` (npm
// @bufbuild/buf, installed by scripts/install-deps.sh) lists and calls the
// real server's methods with no local copy of any .proto. Regression: gRPC's
// default health service was listed by reflection without its descriptor, so
// `buf curl --list-methods` failed with "failed to find service named
// grpc.health.v1.Health in schema".
#include <gtest/gtest.h>

#include <map>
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
// symbol. For every service, health included, the answer must hold the
// descriptor of the file that defines it, with the service and its methods.
TEST_F(ReflectionTest, ReflectionDescribesEveryService) {
  std::map<std::string, std::set<std::string>> services = {
      {"grpc.health.v1.Health", {"Check", "Watch"}}};
  for (const RpcInfo& info : RpcTable()) {
    const std::string method = std::string(info.full_method).substr(1);
    services[method.substr(0, method.find('/'))].insert(method.substr(method.find('/') + 1));
  }
  for (const auto& [service, methods] : services) {
    std::string out;
    ASSERT_EQ(Buf("-d '{\"file_containing_symbol\":\"" + service + "\"}' " +
                      Url("grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo"),
                  &out),
              0)
        << service << ": " << out;
    const nlohmann::json reply = nlohmann::json::parse(out);
    ASSERT_TRUE(reply.contains("fileDescriptorResponse")) << service << ": " << out;
    std::string decoded;  // every file of the answer, base64-decoded
    for (const auto& file : reply["fileDescriptorResponse"]["fileDescriptorProto"]) {
      std::string bytes;
      ASSERT_EQ(RunCommand("printf '%s' '" + file.get<std::string>() + "' | base64 -d", &bytes), 0);
      decoded += bytes;
    }
    const std::string name = service.substr(service.rfind('.') + 1);
    EXPECT_NE(decoded.find(name), std::string::npos) << service;
    for (const std::string& method : methods) {
      EXPECT_NE(decoded.find(method), std::string::npos) << service << "/" << method;
    }
  }
}

}  // namespace
}  // namespace pointmark::server
