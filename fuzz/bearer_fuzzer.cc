// Fuzz target: the authorization metadata of a call, from the header value to
// the token lookup, on a real escrow (SQLite file in a temp dir) that holds one
// token. Property: a value authenticates exactly when it is "Bearer" (any
// case), one or more spaces and that token, with only trailing spaces or CR
// after it; and then as that token's id and role.
#include <stdlib.h>
#include <unistd.h>

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "fuzz/fuzz_check.h"
#include "server/authenticator.h"
#include "storage/escrow.h"

namespace pointmark::fuzz {
namespace {

struct Fixture {
  std::unique_ptr<storage::Escrow> escrow;
  storage::NewToken token;
};

Fixture* MakeFixture() {
  const char* base = std::getenv("TMPDIR");
  std::string dir = std::string(base != nullptr ? base : "/tmp") + "/pm_bearer_fuzz_XXXXXX";
  PM_FUZZ_CHECK(::mkdtemp(dir.data()) != nullptr);
  static std::string made_dir;  // removed when the run ends
  made_dir = dir;
  std::atexit([] {
    std::error_code ignored;
    std::filesystem::remove_all(made_dir, ignored);
  });
  storage::EscrowOptions options;
  options.data_dir = dir + "/data";
  Result<storage::MasterKey> key = storage::MasterKey::FromBytes(std::string(32, 'f'));
  PM_FUZZ_CHECK(key.ok());
  auto escrow = storage::Escrow::Open(options, *key);
  PM_FUZZ_CHECK(escrow.ok());
  auto* fixture = new Fixture{std::move(*escrow), {}};
  const Status made = fixture->escrow->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(fixture->token, tx.tokens().Create("fuzz", storage::Role::kLegal));
    return tx.audit().Append({"fuzz", "CreateToken", fixture->token.info.id, "OK"}).status();
  });
  PM_FUZZ_CHECK(made.ok());
  return fixture;
}

// The rule of ParseBearer, restated independently.
bool IsBearerOf(std::string_view value, const std::string& token) {
  constexpr std::string_view kScheme = "bearer";
  if (value.size() <= kScheme.size()) return false;
  for (size_t i = 0; i < kScheme.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(value[i])) != kScheme[i]) return false;
  }
  value.remove_prefix(kScheme.size());
  if (value.empty() || value.front() != ' ') return false;
  while (!value.empty() && value.front() == ' ') value.remove_prefix(1);
  if (value.substr(0, token.size()) != token) return false;
  value.remove_prefix(token.size());
  for (char c : value) {
    if (c != ' ' && c != '\r') return false;
  }
  return true;
}

}  // namespace
}  // namespace pointmark::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace pointmark;
  static fuzz::Fixture* fixture = fuzz::MakeFixture();  // one escrow for the whole run
  // The first byte, when odd, puts the real token after the input: random
  // bytes alone would never reach the success path.
  std::string value(reinterpret_cast<const char*>(data), size);
  if (size > 0 && (data[0] & 1) != 0) value = value.substr(1) + fixture->token.token;
  server::Authenticator authenticator(fixture->escrow.get());
  Result<storage::Principal> principal = authenticator.Authenticate(value);
  const bool expected = fuzz::IsBearerOf(value, fixture->token.token);
  PM_FUZZ_CHECK(principal.ok() == expected);
  if (principal.ok()) {
    PM_FUZZ_CHECK(principal->token_id == fixture->token.info.id);
    PM_FUZZ_CHECK(principal->role == storage::Role::kLegal);
  } else {
    PM_FUZZ_CHECK(principal.status().code() == StatusCode::kUnauthenticated);
    // Never echo what was sent: the token must not reach a message or log.
    PM_FUZZ_CHECK(principal.status().message().find(fixture->token.token) == std::string::npos);
  }
  PM_FUZZ_CHECK(authenticator.Authenticate(std::nullopt).status().code() ==
                StatusCode::kUnauthenticated);
  return 0;
}
