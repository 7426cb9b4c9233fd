// The unary administration commands: assets, keys, tokens, claims, audit, gc.
// Each is one RPC (or one per page with --all), printed as text or --json.
#include <fstream>
#include <iostream>
#include <sstream>

#include "client/command.h"
#include "client/file_transfer.h"
#include "client/proto_json.h"
#include "evidence/ed25519.h"
#include "evidence/report_check.h"
#include "pointmark/v1/admin.grpc.pb.h"

namespace pointmark::client {
namespace {

namespace pb = ::pointmark::v1;

// Runs one unary call with the connection's deadline and token. `call` gets a
// prepared context and returns the status.
template <typename Call>
grpc::Status Unary(const Connection& conn, Call call) {
  grpc::ClientContext context;
  conn.Prepare(&context);
  return call(&context);
}

// Prints `doc` as JSON or as "key: value" text; returns kOk.
int PrintMessage(const Connection& conn, const nlohmann::ordered_json& doc) {
  if (conn.global().json) {
    std::cout << doc.dump(2) << "\n";
  } else {
    PrintText(std::cout, doc);
  }
  return ToInt(ExitCode::kOk);
}

// Prints a list as JSON {"<key>": [...], "next_page_token": "..."} or as a table;
// in text mode a pending page token is named on stderr.
int PrintList(const Connection& conn, const std::string& key, const nlohmann::ordered_json& rows,
              const std::vector<std::string>& columns, const std::string& next_page_token) {
  if (conn.global().json) {
    nlohmann::ordered_json doc = {{key, rows}};
    if (key != "versions" && key != "tokens") doc["next_page_token"] = next_page_token;
    std::cout << doc.dump(2) << "\n";
  } else {
    PrintTable(std::cout, rows, columns);
    if (!next_page_token.empty()) {
      std::cerr << "pointmark: more results: add --page-token " << next_page_token
                << " (or --all)\n";
    }
  }
  return ToInt(ExitCode::kOk);
}

template <typename Message>
nlohmann::ordered_json Rows(const google::protobuf::RepeatedPtrField<Message>& items) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (const Message& m : items) rows.push_back(ToJson(m));
  return rows;
}

struct PageOptions {
  uint32_t page_size = 0;
  std::string page_token;
  bool all = false;
};

void AddPageOptions(CLI::App* cmd, PageOptions* p) {
  cmd->add_option("--page-size", p->page_size, "results per page (server default 50, max 500)");
  cmd->add_option("--page-token", p->page_token, "continue from a previous page");
  cmd->add_flag("--all", p->all, "follow page tokens to the end");
}

// Sets the subcommand's action to `run(options, connection)`.
template <typename Options, typename Run>
void OnSelect(CLI::App* cmd, Command* chosen, std::shared_ptr<Options> o, Run run) {
  cmd->callback([=] { *chosen = [=](const Connection& c) { return run(*o, c); }; });
}

// ---------------------------------------------------------------- assets

void AddAssets(CLI::App& app, Command* chosen) {
  CLI::App* group = app.add_subcommand("assets", "Read recorded assets (pipeline, legal, admin)");
  group->require_subcommand(1);

  auto id = std::make_shared<std::string>();
  CLI::App* get = group->add_subcommand("get", "Show one asset");
  get->add_option("ASSET_ID", *id, "asset id")->required();
  OnSelect(get, chosen, id, [](const std::string& asset_id, const Connection& conn) {
    auto stub = pb::AssetService::NewStub(conn.channel());
    pb::GetAssetRequest req;
    req.set_asset_id(asset_id);
    pb::Asset asset;
    grpc::Status s = Unary(conn, [&](auto* ctx) { return stub->GetAsset(ctx, req, &asset); });
    if (!s.ok()) return ReportRpcError("assets get", s, conn.config().server);
    return PrintMessage(conn, ToJson(asset));
  });

  auto page = std::make_shared<PageOptions>();
  CLI::App* list = group->add_subcommand("list", "List assets, newest first");
  AddPageOptions(list, page.get());
  OnSelect(list, chosen, page, [](const PageOptions& p, const Connection& conn) {
    auto stub = pb::AssetService::NewStub(conn.channel());
    pb::ListAssetsRequest req;
    req.set_page_size(p.page_size);
    req.set_page_token(p.page_token);
    nlohmann::ordered_json rows = nlohmann::ordered_json::array();
    pb::ListAssetsResponse resp;
    do {
      grpc::Status s = Unary(conn, [&](auto* ctx) { return stub->ListAssets(ctx, req, &resp); });
      if (!s.ok()) return ReportRpcError("assets list", s, conn.config().server);
      for (auto& row : Rows(resp.assets())) rows.push_back(std::move(row));
      req.set_page_token(resp.next_page_token());
    } while (p.all && !resp.next_page_token().empty());
    return PrintList(conn, "assets", rows,
                     {"asset_id", "name", "external_id", "recipient", "points", "key_name",
                      "key_version", "created"},
                     p.all ? "" : resp.next_page_token());
  });
}

// ---------------------------------------------------------------- keys

struct KeyOptions {
  std::string name;
  uint32_t version = 0;
};

int PrintKey(const Connection& conn, const char* what, const grpc::Status& s,
             const pb::KeyVersion& key) {
  if (!s.ok()) return ReportRpcError(what, s, conn.config().server);
  return PrintMessage(conn, ToJson(key));
}

// Reads a local file of at most `limit` bytes into *out; an error message otherwise.
std::optional<std::string> ReadLocalFile(const std::string& path, uint64_t limit,
                                         std::string* out) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return "cannot read " + path;
  const std::streamoff size = in.tellg();
  if (size < 0) return "cannot read " + path;
  if (static_cast<uint64_t>(size) > limit) {
    return path + " has " + std::to_string(size) + " bytes, more than " + std::to_string(limit);
  }
  out->assign(static_cast<size_t>(size), '\0');
  in.seekg(0);
  if (!in.read(out->data(), size)) return "cannot read " + path;
  return std::nullopt;
}

// Writes `bytes` to `path` atomically (a temporary file renamed over it).
std::optional<std::string> WriteLocalFile(const std::string& path, std::string_view bytes) {
  std::unique_ptr<AtomicOutputFile> file;
  if (auto err = AtomicOutputFile::Open(path, &file)) return err;
  if (auto err = file->Append(bytes)) return err;
  return file->Commit();
}

struct EvidenceKeyOptions {
  uint32_t version = 0;  // 0 = the primary
  std::string out;
};

// `keys evidence-public-key`, `keys rotate-evidence`: the claim-signing key.
void AddEvidenceKeyCommands(CLI::App* group, Command* chosen) {
  auto o = std::make_shared<EvidenceKeyOptions>();
  CLI::App* pub = group->add_subcommand(
      "evidence-public-key",
      "Print the public key (PEM) that checks claim reports (legal, admin); --json lists all");
  pub->add_option("--version", o->version, "this version (default: the one signing now)");
  pub->add_option("--out", o->out, "write the PEM to this file instead of stdout");
  OnSelect(pub, chosen, o, [](const EvidenceKeyOptions& opt, const Connection& conn) {
    auto stub = pb::ClaimService::NewStub(conn.channel());
    pb::ListEvidenceKeysResponse resp;
    auto s = Unary(conn, [&](auto* ctx) {
      return stub->ListEvidenceKeys(ctx, pb::ListEvidenceKeysRequest(), &resp);
    });
    if (!s.ok()) return ReportRpcError("keys evidence-public-key", s, conn.config().server);
    if (conn.global().json && opt.out.empty()) {
      return PrintList(conn, "keys", Rows(resp.keys()), {}, "");
    }
    for (const pb::EvidenceKey& k : resp.keys()) {
      if (opt.version != 0 ? k.version() != opt.version : !k.primary()) continue;
      if (opt.out.empty()) {
        std::cout << k.public_key_pem();
        return ToInt(ExitCode::kOk);
      }
      if (auto err = WriteLocalFile(opt.out, k.public_key_pem())) {
        return ReportError(ExitCode::kInput, *err);
      }
      std::cerr << "pointmark: evidence key version " << k.version() << " written to " << opt.out
                << "\n";
      return ToInt(ExitCode::kOk);
    }
    return ReportError(ExitCode::kNotFound,
                       opt.version != 0 ? "no evidence key version " + std::to_string(opt.version)
                                        : std::string("the server lists no primary evidence key"));
  });

  auto none = std::make_shared<int>(0);
  CLI::App* rot = group->add_subcommand(
      "rotate-evidence",
      "Add the next evidence key version (admin); reports signed before still check with theirs");
  OnSelect(rot, chosen, none, [](const int&, const Connection& conn) {
    auto stub = pb::KeyService::NewStub(conn.channel());
    pb::EvidenceKey key;
    auto s = Unary(conn, [&](auto* ctx) {
      return stub->RotateEvidenceKey(ctx, pb::RotateEvidenceKeyRequest(), &key);
    });
    if (!s.ok()) return ReportRpcError("keys rotate-evidence", s, conn.config().server);
    return PrintMessage(conn, ToJson(key));
  });
}

void AddKeys(CLI::App& app, Command* chosen) {
  CLI::App* group = app.add_subcommand(
      "keys", "Manage watermark keys (admin). No command ever shows key material.");
  group->require_subcommand(1);

  auto create = std::make_shared<KeyOptions>();
  CLI::App* c = group->add_subcommand("create", "Create a key (version 1, primary)");
  c->add_option("NAME", create->name, "key name")->required();
  OnSelect(c, chosen, create, [](const KeyOptions& o, const Connection& conn) {
    auto stub = pb::KeyService::NewStub(conn.channel());
    pb::CreateKeyRequest req;
    req.set_name(o.name);
    pb::KeyVersion key;
    auto s = Unary(conn, [&](auto* ctx) { return stub->CreateKey(ctx, req, &key); });
    return PrintKey(conn, "keys create", s, key);
  });

  auto rotate = std::make_shared<KeyOptions>();
  CLI::App* r = group->add_subcommand(
      "rotate", "Add a new primary version; older versions still verify their assets");
  r->add_option("NAME", rotate->name, "key name")->required();
  OnSelect(r, chosen, rotate, [](const KeyOptions& o, const Connection& conn) {
    auto stub = pb::KeyService::NewStub(conn.channel());
    pb::RotateKeyRequest req;
    req.set_name(o.name);
    pb::KeyVersion key;
    auto s = Unary(conn, [&](auto* ctx) { return stub->RotateKey(ctx, req, &key); });
    return PrintKey(conn, "keys rotate", s, key);
  });

  auto list = std::make_shared<KeyOptions>();
  CLI::App* l = group->add_subcommand("list", "List key versions");
  l->add_option("NAME", list->name, "only this key (default: all)");
  OnSelect(l, chosen, list, [](const KeyOptions& o, const Connection& conn) {
    auto stub = pb::KeyService::NewStub(conn.channel());
    pb::ListKeysRequest req;
    req.set_name(o.name);
    pb::ListKeysResponse resp;
    auto s = Unary(conn, [&](auto* ctx) { return stub->ListKeys(ctx, req, &resp); });
    if (!s.ok()) return ReportRpcError("keys list", s, conn.config().server);
    return PrintList(conn, "versions", Rows(resp.versions()),
                     {"name", "version", "primary", "enabled", "created"}, "");
  });

  for (const bool enable : {false, true}) {
    auto o = std::make_shared<KeyOptions>();
    CLI::App* cmd = group->add_subcommand(
        enable ? "enable" : "disable",
        enable ? "Re-enable a key version"
               : "Disable a key version: Embed and Verify refuse it until re-enabled");
    cmd->add_option("NAME", o->name, "key name")->required();
    cmd->add_option("VERSION", o->version, "version number")->required();
    OnSelect(cmd, chosen, o, [enable](const KeyOptions& k, const Connection& conn) {
      auto stub = pb::KeyService::NewStub(conn.channel());
      pb::SetKeyVersionEnabledRequest req;
      req.set_name(k.name);
      req.set_version(k.version);
      req.set_enabled(enable);
      pb::KeyVersion key;
      auto s = Unary(conn, [&](auto* ctx) { return stub->SetKeyVersionEnabled(ctx, req, &key); });
      return PrintKey(conn, enable ? "keys enable" : "keys disable", s, key);
    });
  }
  AddEvidenceKeyCommands(group, chosen);
}

// ---------------------------------------------------------------- tokens

struct TokenOptions {
  std::string role;
  std::string name;
  std::string token_id;
};

void AddTokens(CLI::App& app, Command* chosen) {
  CLI::App* group = app.add_subcommand("tokens", "Manage bearer tokens (admin)");
  group->require_subcommand(1);

  auto create = std::make_shared<TokenOptions>();
  CLI::App* c = group->add_subcommand(
      "create",
      "Create a token. Its secret is shown once: alone on the last line of stdout\n"
      "(details go to stderr), or as \"secret\" with --json.");
  c->add_option("--role", create->role, "pipeline, legal or admin")->required();
  c->add_option("--name", create->name, "label, e.g. the person or system holding it");
  OnSelect(c, chosen, create, [](const TokenOptions& o, const Connection& conn) {
    auto stub = pb::TokenService::NewStub(conn.channel());
    pb::CreateTokenRequest req;
    req.set_role(o.role);
    req.set_name(o.name);
    pb::CreateTokenResponse resp;
    auto s = Unary(conn, [&](auto* ctx) { return stub->CreateToken(ctx, req, &resp); });
    if (!s.ok()) return ReportRpcError("tokens create", s, conn.config().server);
    if (conn.global().json) return PrintMessage(conn, ToJson(resp));
    std::cerr << "created token " << resp.token().token_id() << " (role " << resp.token().role()
              << (resp.token().name().empty() ? "" : ", name " + resp.token().name())
              << "); the secret below is not stored and cannot be shown again\n";
    std::cout << resp.secret() << std::endl;
    return ToInt(ExitCode::kOk);
  });

  auto none = std::make_shared<TokenOptions>();
  CLI::App* l = group->add_subcommand("list", "List tokens (never their secrets)");
  OnSelect(l, chosen, none, [](const TokenOptions&, const Connection& conn) {
    auto stub = pb::TokenService::NewStub(conn.channel());
    pb::ListTokensResponse resp;
    auto s = Unary(
        conn, [&](auto* ctx) { return stub->ListTokens(ctx, pb::ListTokensRequest(), &resp); });
    if (!s.ok()) return ReportRpcError("tokens list", s, conn.config().server);
    return PrintList(conn, "tokens", Rows(resp.tokens()),
                     {"token_id", "name", "role", "revoked", "created"}, "");
  });

  auto revoke = std::make_shared<TokenOptions>();
  CLI::App* r = group->add_subcommand("revoke", "Revoke a token; it fails from the next call on");
  r->add_option("TOKEN_ID", revoke->token_id, "token id from tokens list")->required();
  OnSelect(r, chosen, revoke, [](const TokenOptions& o, const Connection& conn) {
    auto stub = pb::TokenService::NewStub(conn.channel());
    pb::RevokeTokenRequest req;
    req.set_token_id(o.token_id);
    pb::Token token;
    auto s = Unary(conn, [&](auto* ctx) { return stub->RevokeToken(ctx, req, &token); });
    if (!s.ok()) return ReportRpcError("tokens revoke", s, conn.config().server);
    return PrintMessage(conn, ToJson(token));
  });
}

// ---------------------------------------------------------------- claims, audit

// A claim with its recorded report parsed, when it is JSON, for readability.
nlohmann::ordered_json ClaimJson(const pb::Claim& claim) {
  nlohmann::ordered_json doc = ToJson(claim);
  nlohmann::ordered_json report =
      nlohmann::ordered_json::parse(claim.report_json(), nullptr, false);
  if (!report.is_discarded()) {
    doc.erase("report_json");
    doc["report"] = std::move(report);
  }
  return doc;
}

struct ClaimReportOptions {
  std::string claim_id;
  std::string file;
  std::string public_key;
};

// A report is a page with pictures, not an upload: 64 MiB bounds any real one.
constexpr uint64_t kMaxReportBytes = 64ull << 20;

// `claims report` (from the server) and `claims check` (offline).
void AddClaimReportCommands(CLI::App* group, Command* chosen) {
  auto r = std::make_shared<ClaimReportOptions>();
  CLI::App* report = group->add_subcommand(
      "report", "Write a claim's signed, self-contained HTML report (print it to PDF as is)");
  report->add_option("CLAIM_ID", r->claim_id, "claim id printed by verify, identify or trace")
      ->required();
  report->add_option("--out", r->file, "the HTML file to write")->required();
  OnSelect(report, chosen, r, [](const ClaimReportOptions& opt, const Connection& conn) {
    auto stub = pb::ClaimService::NewStub(conn.channel());
    pb::GetClaimReportRequest req;
    req.set_claim_id(opt.claim_id);
    pb::ClaimReport resp;
    auto s = Unary(conn, [&](auto* ctx) { return stub->GetClaimReport(ctx, req, &resp); });
    if (!s.ok()) return ReportRpcError("claims report", s, conn.config().server);
    if (auto err = WriteLocalFile(opt.file, resp.html()))
      return ReportError(ExitCode::kInput, *err);
    std::cerr << "pointmark: report of " << resp.claim_id() << " written to " << opt.file
              << " (signed by evidence key version " << resp.evidence_key_version() << ")\n";
    return ToInt(ExitCode::kOk);
  });

  auto c = std::make_shared<ClaimReportOptions>();
  CLI::App* check = group->add_subcommand(
      "check",
      "Check a report offline: exit 0 when its signature and every shown value are intact, 1 "
      "when anything was changed, 3 when it is not a report or was cut short");
  check->add_option("FILE", c->file, "the report (HTML)")->required();
  check
      ->add_option("--public-key", c->public_key,
                   "the evidence public key (PEM, from `keys evidence-public-key`)")
      ->required();
  OnSelect(check, chosen, c, [](const ClaimReportOptions& opt, const Connection& conn) {
    std::string pem, html;
    if (auto err = ReadLocalFile(opt.public_key, 64 << 10, &pem)) {
      return ReportError(ExitCode::kInput, "--public-key: " + *err);
    }
    Result<std::string> key = evidence::Ed25519PublicKeyFromPem(pem);
    if (!key.ok())
      return ReportError(ExitCode::kInput, opt.public_key + ": " + key.status().message());
    if (auto err = ReadLocalFile(opt.file, kMaxReportBytes, &html)) {
      return ReportError(ExitCode::kInput, *err);
    }
    Result<evidence::ReportCheck> checked = evidence::CheckReport(html, *key);
    if (!checked.ok())
      return ReportError(ExitCode::kInput, opt.file + ": " + checked.status().message());
    if (conn.global().json) {
      nlohmann::ordered_json doc = {{"authentic", checked->authentic},
                                    {"claim_id", checked->claim_id},
                                    {"decision", checked->decision},
                                    {"evidence_key_version", checked->key_version},
                                    {"problem", checked->problem}};
      std::cout << doc.dump(2) << "\n";
    } else if (checked->authentic) {
      std::cout << "authentic: claim " << checked->claim_id << " (" << checked->decision
                << "), signed by evidence key version " << checked->key_version << "\n";
    } else {
      std::cout << "NOT authentic: " << checked->problem << "\n";
    }
    return ToInt(checked->authentic ? ExitCode::kOk : ExitCode::kNegative);
  });
}

struct ClaimListOptions {
  PageOptions page;
  std::string asset;
  std::string since;
  std::string until;
  std::string decision;
};

void AddClaims(CLI::App& app, Command* chosen) {
  CLI::App* group =
      app.add_subcommand("claims", "Read recorded verification claims (legal, admin)");
  group->require_subcommand(1);

  auto id = std::make_shared<std::string>();
  CLI::App* get = group->add_subcommand("get", "Show one claim with its full report");
  get->add_option("CLAIM_ID", *id, "claim id printed by verify")->required();
  OnSelect(get, chosen, id, [](const std::string& claim_id, const Connection& conn) {
    auto stub = pb::ClaimService::NewStub(conn.channel());
    pb::GetClaimRequest req;
    req.set_claim_id(claim_id);
    pb::Claim claim;
    auto s = Unary(conn, [&](auto* ctx) { return stub->GetClaim(ctx, req, &claim); });
    if (!s.ok()) return ReportRpcError("claims get", s, conn.config().server);
    return PrintMessage(conn, ClaimJson(claim));
  });

  AddClaimReportCommands(group, chosen);

  auto o = std::make_shared<ClaimListOptions>();
  CLI::App* list = group->add_subcommand("list", "List claims, newest first");
  list->add_option("--asset", o->asset, "only claims about this asset");
  list->add_option("--since", o->since, "from this time, inclusive (RFC 3339 or YYYY-MM-DD, UTC)");
  list->add_option("--until", o->until, "before this time, exclusive (RFC 3339 or YYYY-MM-DD)");
  list->add_option("--decision", o->decision, "present or absent")
      ->check(CLI::IsMember({"present", "absent"}));
  AddPageOptions(list, &o->page);
  OnSelect(list, chosen, o, [](const ClaimListOptions& opt, const Connection& conn) {
    pb::ListClaimsRequest req;
    req.set_asset_id(opt.asset);
    req.set_decision(opt.decision);
    req.set_page_size(opt.page.page_size);
    req.set_page_token(opt.page.page_token);
    if (!opt.since.empty() && !ParseTimestamp(opt.since, req.mutable_since())) {
      return ReportError(ExitCode::kUsage, "--since: not a time: " + opt.since);
    }
    if (!opt.until.empty() && !ParseTimestamp(opt.until, req.mutable_until())) {
      return ReportError(ExitCode::kUsage, "--until: not a time: " + opt.until);
    }
    auto stub = pb::ClaimService::NewStub(conn.channel());
    nlohmann::ordered_json rows = nlohmann::ordered_json::array();
    pb::ListClaimsResponse resp;
    do {
      auto s = Unary(conn, [&](auto* ctx) { return stub->ListClaims(ctx, req, &resp); });
      if (!s.ok()) return ReportRpcError("claims list", s, conn.config().server);
      for (const pb::Claim& c : resp.claims()) {
        // The table stays one line per claim; --json carries the full reports.
        rows.push_back(conn.global().json ? ClaimJson(c) : ToJson(c));
      }
      req.set_page_token(resp.next_page_token());
    } while (opt.page.all && !resp.next_page_token().empty());
    return PrintList(
        conn, "claims", rows,
        {"claim_id", "time", "asset_id", "decision", "p_value", "c_hat", "suspect_name", "caller"},
        opt.page.all ? "" : resp.next_page_token());
  });
}

void AddAudit(CLI::App& app, Command* chosen) {
  CLI::App* group = app.add_subcommand("audit", "Check the tamper-evident audit log (admin)");
  group->require_subcommand(1);
  auto anchor = std::make_shared<std::string>();
  CLI::App* verify = group->add_subcommand(
      "verify",
      "Recompute the audit log's hash chain; exits 1 if an entry was altered, or if the log no "
      "longer holds --anchor");
  verify->add_option("--anchor", *anchor,
                     "SEQ:HASH of an earlier head, kept outside the escrow: detects a rollback");
  OnSelect(verify, chosen, anchor, [](const std::string& anchor, const Connection& conn) {
    auto stub = pb::ClaimService::NewStub(conn.channel());
    pb::VerifyAuditLogRequest req;
    req.set_anchor(anchor);
    pb::VerifyAuditLogResponse resp;
    auto s = Unary(conn, [&](auto* ctx) { return stub->VerifyAuditLog(ctx, req, &resp); });
    if (!s.ok()) return ReportRpcError("audit verify", s, conn.config().server);
    if (conn.global().json) {
      std::cout << ToJson(resp).dump(2) << "\n";
    } else if (resp.ok()) {
      std::cout << "audit log ok: " << resp.entries() << " entries; head " << resp.head().seq()
                << ":" << resp.head().hash() << (anchor.empty() ? "" : "; holds the anchor")
                << "\n";
    } else {
      std::cout << "audit log BROKEN at entry " << resp.first_bad_seq() << " of " << resp.entries()
                << ": " << resp.problem() << "\n";
    }
    return ToInt(resp.ok() ? ExitCode::kOk : ExitCode::kNegative);
  });
}

// ---------------------------------------------------------------- gc

void AddGc(CLI::App& app, Command* chosen) {
  CLI::App* gc = app.add_subcommand(
      "gc",
      "Remove blobs no asset references that are older than the server's grace period (admin)");
  auto none = std::make_shared<int>();
  OnSelect(gc, chosen, none, [](int, const Connection& conn) {
    auto stub = pb::MaintenanceService::NewStub(conn.channel());
    pb::CollectGarbageResponse resp;
    auto s = Unary(conn, [&](auto* ctx) {
      return stub->CollectGarbage(ctx, pb::CollectGarbageRequest(), &resp);
    });
    if (!s.ok()) return ReportRpcError("gc", s, conn.config().server);
    return PrintMessage(conn, ToJson(resp));
  });
}

}  // namespace

void AddAdminCommands(CLI::App& app, Command* chosen) {
  AddAssets(app, chosen);
  AddKeys(app, chosen);
  AddTokens(app, chosen);
  AddClaims(app, chosen);
  AddAudit(app, chosen);
  AddGc(app, chosen);
}

}  // namespace pointmark::client
