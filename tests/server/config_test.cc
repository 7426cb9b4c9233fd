#include "server/config.h"

#include <gtest/gtest.h>

namespace pointmark::server {
namespace {

EnvLookup Env(std::map<std::string, std::string> vars) {
  return [vars](const std::string& name) -> std::optional<std::string> {
    auto it = vars.find(name);
    if (it == vars.end()) return std::nullopt;
    return it->second;
  };
}

TEST(ConfigTest, DefaultsWithoutAnySource) {
  auto c = ResolveConfig({}, Env({}), std::nullopt);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  ServerConfig defaults;
  EXPECT_EQ(c->listen, defaults.listen);
  EXPECT_EQ(c->max_upload_bytes, defaults.max_upload_bytes);
  EXPECT_FALSE(c->allow_insecure_remote);
  EXPECT_GE(c->effective_workers(), 1);
}

TEST(ConfigTest, FlagsBeatEnvBeatFileBeatDefaults) {
  std::string file = R"({"max_points": 10, "workers": 3, "listen": "127.0.0.1:1",
                        "allow_insecure_remote": true, "log_level": "debug"})";
  auto env = Env({{"POINTMARK_MAX_POINTS", "20"}, {"POINTMARK_WORKERS", "4"}});
  auto c = ResolveConfig({{"max_points", "30"}}, env, file);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->max_points, 30);           // flag
  EXPECT_EQ(c->workers, 4);               // env over file
  EXPECT_EQ(c->listen, "127.0.0.1:1");    // file over default
  EXPECT_TRUE(c->allow_insecure_remote);  // file boolean
  EXPECT_EQ(c->log_level, "debug");
  EXPECT_EQ(c->max_streams, ServerConfig{}.max_streams);  // default
}

TEST(ConfigTest, EveryFlagHasAnEnvAndFileSpelling) {
  for (const SettingInfo& s : Settings()) {
    std::string value = s.boolean ? "true" : s.key == "log_level" ? "warn" : "7";
    auto from_env = ResolveConfig({}, Env({{EnvName(s.key), value}}), std::nullopt);
    EXPECT_TRUE(from_env.ok()) << s.key << ": " << from_env.status().ToString();
    auto from_file = ResolveConfig({}, Env({}), "{\"" + s.key + "\": \"" + value + "\"}");
    EXPECT_TRUE(from_file.ok()) << s.key << ": " << from_file.status().ToString();
    EXPECT_EQ(FlagName(s.key).substr(0, 2), "--");
    EXPECT_EQ(FlagName(s.key).find('_'), std::string::npos);
  }
}

TEST(ConfigTest, BadValuesNameTheSettingAndTheSource) {
  auto c = ResolveConfig({}, Env({{"POINTMARK_MAX_POINTS", "many"}}), std::nullopt);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(c.status().message().find("max_points from POINTMARK_MAX_POINTS"), std::string::npos)
      << c.status().message();
  EXPECT_FALSE(ResolveConfig({{"max_upload_bytes", "0"}}, Env({}), std::nullopt).ok());
  EXPECT_FALSE(ResolveConfig({{"workers", "-1"}}, Env({}), std::nullopt).ok());
  EXPECT_FALSE(ResolveConfig({{"log_level", "loud"}}, Env({}), std::nullopt).ok());
  EXPECT_FALSE(ResolveConfig({}, Env({}), std::string("{\"no_such\": 1}")).ok());
  EXPECT_FALSE(ResolveConfig({}, Env({}), std::string("[1, 2]")).ok());
  EXPECT_FALSE(ResolveConfig({}, Env({}), std::string("{not json")).ok());
  EXPECT_FALSE(ResolveConfig({}, Env({}), std::string("{\"workers\": 1.5}")).ok());
}

TEST(ConfigTest, LoopbackDetection) {
  EXPECT_TRUE(IsLoopbackHost("127.0.0.1:50051"));
  EXPECT_TRUE(IsLoopbackHost("127.1.2.3:1"));
  EXPECT_TRUE(IsLoopbackHost("localhost:80"));
  EXPECT_TRUE(IsLoopbackHost("[::1]:80"));
  EXPECT_FALSE(IsLoopbackHost("0.0.0.0:50051"));
  EXPECT_FALSE(IsLoopbackHost("[::]:50051"));
  EXPECT_FALSE(IsLoopbackHost("127.example.com:1"));
  EXPECT_FALSE(IsLoopbackHost("10.0.0.1:1"));
}

TEST(ConfigTest, UploadBudgetMustHoldTheLargestUpload) {
  ServerConfig c;
  c.data_dir = "/tmp/x";
  EXPECT_GE(c.upload_budget_bytes, c.max_upload_bytes);
  c.max_upload_bytes = 2'000'000;
  c.upload_budget_bytes = 1000;
  const Status s = ValidateServeConfig(c);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("upload_budget_bytes (1000) must be at least max_upload_bytes"),
            std::string::npos)
      << s.ToString();
  c.upload_budget_bytes = 2'000'000;
  EXPECT_TRUE(ValidateServeConfig(c).ok());
}

TEST(ConfigTest, ServeValidationRefusesPlaintextOnTheNetworkUnlessAllowed) {
  ServerConfig c;
  c.data_dir = "/tmp/x";
  EXPECT_TRUE(ValidateServeConfig(c).ok());
  c.listen = "0.0.0.0:50051";
  Status s = ValidateServeConfig(c);
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("--allow-insecure-remote"), std::string::npos);
  c.allow_insecure_remote = true;
  EXPECT_TRUE(ValidateServeConfig(c).ok());
  c.allow_insecure_remote = false;
  c.tls_cert = "cert.pem";
  EXPECT_FALSE(ValidateServeConfig(c).ok());  // key missing
  c.tls_key = "key.pem";
  EXPECT_TRUE(ValidateServeConfig(c).ok());
  c.data_dir.clear();
  EXPECT_EQ(ValidateServeConfig(c).code(), StatusCode::kInvalidArgument);
  ServerConfig bad;
  bad.data_dir = "/tmp/x";
  bad.listen = "127.0.0.1";
  EXPECT_EQ(ValidateServeConfig(bad).code(), StatusCode::kInvalidArgument);
  bad.tls_client_ca = "ca.pem";
  bad.listen = "127.0.0.1:1";
  EXPECT_EQ(ValidateServeConfig(bad).code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace pointmark::server
