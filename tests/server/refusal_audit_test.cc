#include "server/refusal_audit.h"

#include <gtest/gtest.h>

#include "server_test_util.h"

namespace pointmark::server {
namespace {

using testing::EscrowFixture;

// The results of audit entries after `after_seq`, oldest first.
std::vector<std::string> ResultsAfter(storage::Escrow* escrow, int64_t after_seq) {
  std::vector<std::string> results;
  Status s = escrow->WithReadTransaction([&](storage::Tx& tx) -> Status {
    storage::ListAuditOptions options;
    options.page_size = 500;
    PM_ASSIGN_OR_RETURN(storage::Page<storage::AuditEntry> page, tx.audit().List(options));
    for (const auto& e : page.items) {
      if (e.seq > after_seq) results.push_back(e.caller + " " + e.rpc + " " + e.result);
    }
    return Status::Ok();
  });
  EXPECT_TRUE(s.ok()) << s.ToString();
  return results;
}

// Issue 14, finding 7: every refused call wrote one audited, fsync'd commit,
// with no rate limit: a client looping on a forbidden call filled the log.
TEST(RefusalAuditTest, RegressionRepeatedRefusalsAreCountedIntoOneEntryPerWindow) {
  EscrowFixture f;
  const int64_t before = f.escrow()->AuditHeadNow()->seq;
  auto now = std::chrono::steady_clock::time_point{};
  RefusalAuditor refusals(f.escrow(),
                          {.window = std::chrono::seconds(60), .now = [&] { return now; }});

  for (int i = 0; i < 50; ++i) refusals.Record("tok_a", "RotateKey", "PERMISSION_DENIED");
  refusals.Record("tok_b", "RotateKey", "PERMISSION_DENIED");
  refusals.Record("tok_a", "Verify", "NOT_FOUND");
  // The first of each key is written at once; the 49 repeats wait.
  EXPECT_EQ(
      ResultsAfter(f.escrow(), before),
      (std::vector<std::string>{"tok_a RotateKey PERMISSION_DENIED",
                                "tok_b RotateKey PERMISSION_DENIED", "tok_a Verify NOT_FOUND"}));
  refusals.Flush();
  EXPECT_EQ(ResultsAfter(f.escrow(), before).back(),
            "tok_a RotateKey PERMISSION_DENIED x49 more within 60 s");
  EXPECT_EQ(ResultsAfter(f.escrow(), before).size(), 4u);

  // Within the same window, repeats keep counting; after it, the next refusal
  // is written at once and the pending count first.
  now += std::chrono::seconds(30);
  for (int i = 0; i < 5; ++i) refusals.Record("tok_a", "RotateKey", "PERMISSION_DENIED");
  now += std::chrono::seconds(31);
  refusals.Record("tok_a", "RotateKey", "PERMISSION_DENIED");
  std::vector<std::string> results = ResultsAfter(f.escrow(), before);
  ASSERT_EQ(results.size(), 6u);
  EXPECT_EQ(results[4], "tok_a RotateKey PERMISSION_DENIED x5 more within 60 s");
  EXPECT_EQ(results[5], "tok_a RotateKey PERMISSION_DENIED");
  EXPECT_TRUE(f.escrow()->VerifyAuditLog()->ok);
}

TEST(RefusalAuditTest, DestructionFlushesWhatIsPending) {
  EscrowFixture f;
  const int64_t before = f.escrow()->AuditHeadNow()->seq;
  {
    RefusalAuditor refusals(f.escrow());
    for (int i = 0; i < 3; ++i) refusals.Record("tok_a", "Embed", "INVALID_ARGUMENT");
  }
  EXPECT_EQ(ResultsAfter(f.escrow(), before),
            (std::vector<std::string>{"tok_a Embed INVALID_ARGUMENT",
                                      "tok_a Embed INVALID_ARGUMENT x2 more within 60 s"}));
}

}  // namespace
}  // namespace pointmark::server
