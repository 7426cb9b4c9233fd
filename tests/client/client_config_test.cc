#include "client/client_config.h"

#include <sys/stat.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include <gtest/gtest.h>

namespace pointmark::client {
namespace {

namespace fs = std::filesystem;

class ClientConfigTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/pointmark_client_config_XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    // No test may read the developer's real ~/.config.
    env_["HOME"] = dir_ + "/home";
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string WriteFile(const std::string& name, const std::string& text) {
    const fs::path path = fs::path(dir_) / name;
    fs::create_directories(path.parent_path());
    std::ofstream(path) << text;
    ::chmod(path.c_str(), 0600);
    return path.string();
  }

  EnvLookup Env() const {
    return [this](const std::string& name) -> std::optional<std::string> {
      auto it = env_.find(name);
      if (it == env_.end()) return std::nullopt;
      return it->second;
    };
  }

  std::optional<ConfigError> Resolve(const ConfigFlags& flags, ClientConfig* config) const {
    return ResolveConfig(flags, Env(), config);
  }

  std::string dir_;
  std::map<std::string, std::string> env_;
};

TEST_F(ClientConfigTest, DefaultsWhenNothingIsSet) {
  ClientConfig c;
  ASSERT_FALSE(Resolve({}, &c).has_value());
  EXPECT_EQ(c.server, "127.0.0.1:50051");
  EXPECT_EQ(c.token, "");
  EXPECT_FALSE(c.tls);
  EXPECT_EQ(c.config_file, "");
}

TEST_F(ClientConfigTest, FlagBeatsEnvironmentBeatsFileBeatsDefault) {
  const std::string file =
      WriteFile("c.json", R"({"server": "file:1", "token": "file-token", "tls_server_name": "f"})");
  ConfigFlags flags;
  flags.config_file = file;
  env_["POINTMARK_TOKEN"] = "env-token";
  env_["POINTMARK_SERVER"] = "env:2";
  flags.server = "flag:3";

  ClientConfig c;
  ASSERT_FALSE(Resolve(flags, &c).has_value());
  EXPECT_EQ(c.server, "flag:3");      // flag over env and file
  EXPECT_EQ(c.token, "env-token");    // env over file
  EXPECT_EQ(c.tls_server_name, "f");  // file over default
  EXPECT_EQ(c.config_file, file);

  flags.server.clear();
  ClientConfig d;
  ASSERT_FALSE(Resolve(flags, &d).has_value());
  EXPECT_EQ(d.server, "env:2");
}

TEST_F(ClientConfigTest, EmptyFlagOrVariableCountsAsUnset) {
  ConfigFlags flags;
  flags.config_file = WriteFile("c.json", R"({"token": "file-token"})");
  env_["POINTMARK_TOKEN"] = "";
  ClientConfig c;
  ASSERT_FALSE(Resolve(flags, &c).has_value());
  EXPECT_EQ(c.token, "file-token");
}

TEST_F(ClientConfigTest, FindsXdgThenHomeDefaultFile) {
  WriteFile("home/.config/pointmark/config.json", R"({"server": "home:1"})");
  ClientConfig c;
  ASSERT_FALSE(Resolve({}, &c).has_value());
  EXPECT_EQ(c.server, "home:1");

  WriteFile("xdg/pointmark/config.json", R"({"server": "xdg:1"})");
  env_["XDG_CONFIG_HOME"] = dir_ + "/xdg";
  ClientConfig d;
  ASSERT_FALSE(Resolve({}, &d).has_value());
  EXPECT_EQ(d.server, "xdg:1");

  // An explicit file wins over both.
  env_["POINTMARK_CLIENT_CONFIG"] = WriteFile("explicit.json", R"({"server": "explicit:1"})");
  ClientConfig e;
  ASSERT_FALSE(Resolve({}, &e).has_value());
  EXPECT_EQ(e.server, "explicit:1");
}

TEST_F(ClientConfigTest, MissingExplicitFileIsAnInputError) {
  ConfigFlags flags;
  flags.config_file = dir_ + "/absent.json";
  ClientConfig c;
  auto err = Resolve(flags, &c);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->code, ExitCode::kInput);
  EXPECT_NE(err->message.find("absent.json"), std::string::npos);
}

TEST_F(ClientConfigTest, RejectsMalformedFilesNamingTheProblem) {
  struct Case {
    std::string text;
    std::string expect;  // substring of the message
  };
  for (const Case& k : {Case{"{not json", "not a JSON object"}, Case{"[1, 2]", "not a JSON object"},
                        Case{R"({"sever": "x:1"})", "unknown key \"sever\""},
                        Case{R"({"server": 50051})", "\"server\" must be a string"},
                        Case{R"({"tls": "yes"})", "\"tls\" must be a boolean"}}) {
    ConfigFlags flags;
    flags.config_file = WriteFile("bad.json", k.text);
    ClientConfig c;
    auto err = Resolve(flags, &c);
    ASSERT_TRUE(err.has_value()) << k.text;
    EXPECT_EQ(err->code, ExitCode::kInput) << k.text;
    EXPECT_NE(err->message.find(k.expect), std::string::npos) << err->message;
  }
}

TEST_F(ClientConfigTest, RelativeCertificatePathsAreRelativeToTheFile) {
  ConfigFlags flags;
  flags.config_file = WriteFile("sub/c.json", R"({"tls_ca": "ca.pem", "tls_cert": "/abs/c.pem",
                                                  "tls_key": "k.pem"})");
  ClientConfig c;
  ASSERT_FALSE(Resolve(flags, &c).has_value());
  EXPECT_EQ(fs::path(c.tls_ca), fs::path(dir_) / "sub" / "ca.pem");
  EXPECT_EQ(c.tls_cert, "/abs/c.pem");
  EXPECT_EQ(fs::path(c.tls_key), fs::path(dir_) / "sub" / "k.pem");
  EXPECT_TRUE(c.tls);  // a CA implies TLS
}

TEST_F(ClientConfigTest, CertificateWithoutKeyIsAUsageError) {
  ConfigFlags flags;
  flags.tls_cert = "c.pem";
  ClientConfig c;
  auto err = Resolve(flags, &c);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->code, ExitCode::kUsage);
}

TEST_F(ClientConfigTest, ClientCertificateVariablesDoNotCollideWithTheServers) {
  // pointmark-server reads POINTMARK_TLS_CERT/KEY as its own certificate.
  env_["POINTMARK_TLS_CERT"] = "/server/cert.pem";
  env_["POINTMARK_TLS_KEY"] = "/server/key.pem";
  ClientConfig c;
  ASSERT_FALSE(Resolve({}, &c).has_value());
  EXPECT_EQ(c.tls_cert, "");
  EXPECT_FALSE(c.tls);

  env_["POINTMARK_CLIENT_CERT"] = "/client/cert.pem";
  env_["POINTMARK_CLIENT_KEY"] = "/client/key.pem";
  ClientConfig d;
  ASSERT_FALSE(Resolve({}, &d).has_value());
  EXPECT_EQ(d.tls_cert, "/client/cert.pem");
  EXPECT_TRUE(d.tls);
}

TEST(IsLoopbackTest, RecognisesLoopbackForms) {
  for (const char* s : {"127.0.0.1:50051", "127.3.2.1:1", "localhost:50051", "[::1]:50051",
                        "dns:///localhost:50051", "ipv4:127.0.0.1:50051", "unix:/run/pm.sock"}) {
    EXPECT_TRUE(IsLoopback(s)) << s;
  }
  for (const char* s : {"10.0.0.1:50051", "example.com:443", "[2001:db8::1]:50051",
                        "dns:///pointmark.internal:50051", "128.0.0.1:1"}) {
    EXPECT_FALSE(IsLoopback(s)) << s;
  }
}

}  // namespace
}  // namespace pointmark::client
