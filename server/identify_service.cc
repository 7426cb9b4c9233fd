#include "server/identify_service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>

#include "base/parallel.h"
#include "core/extract/detection.h"
#include "core/io/cloud_io.h"
#include "core/report_json.h"
#include "server/asset_features.h"
#include "server/authenticator.h"
#include "server/claim_evidence.h"
#include "server/status_convert.h"
#include "storage/crypto.h"

namespace pointmark::server {
namespace {

// Assets named one by one in the notes of one call; more are counted.
constexpr size_t kNamedInNotes = 10;
// Longest error text quoted in a note.
constexpr size_t kNoteErrorBytes = 300;

Status CheckRequest(const IdentifyRequestData& request) {
  if (request.top_k < 1 || request.top_k > kMaxIdentifyTopK) {
    return InvalidArgument("top_k must be in 1.." + std::to_string(kMaxIdentifyTopK) + ", got " +
                           std::to_string(request.top_k));
  }
  if (!(request.p_threshold > 0 && request.p_threshold < 1)) {
    return InvalidArgument("p_threshold must be in (0, 1), got " +
                           std::to_string(request.p_threshold));
  }
  return Status::Ok();
}

// `items` as notes, the first kNamedInNotes one each, the rest as `more(n)`.
void AppendBounded(const std::vector<std::string>& items,
                   const std::function<std::string(size_t)>& more,
                   std::vector<std::string>* notes) {
  for (size_t i = 0; i < items.size() && i < kNamedInNotes; ++i) notes->push_back(items[i]);
  if (items.size() > kNamedInNotes) notes->push_back(more(items.size() - kNamedInNotes));
}

// "ast_0123 (name)" or "ast_0123" for an unnamed asset.
std::string AssetLabel(const std::string& id, const std::string& name) {
  return name.empty() ? id : id + " (" + BoundMessage(name, 80) + ")";
}

// Global-registration budget of a candidate the ranking found no pose for.
constexpr double kUnconfirmedBudgetSeconds = 0.5;
// Candidates given the full registration search when no ranking pose is
// present: the best ranked, as many as the two cores test side by side (on
// the 1000-asset bench, 5 of the 6 present decisions this pass made were the
// first ranked, 1 the fourth; the search is most of an absent identify's
// time). The others keep their pose test.
constexpr size_t kFullSearchCandidates = 2;
// Watermark tests an identify may run per candidate (the pose alone, then
// the full search): the Sidak correction counts this many per asset.
constexpr int64_t kTestsPerAsset = 2;

// Whether a failed step of the call ended it (the caller went away or the
// server is stopping) rather than one asset's trouble.
bool EndsTheCall(const Status& s) {
  return s.code() == StatusCode::kCancelled || s.code() == StatusCode::kDeadlineExceeded ||
         s.code() == StatusCode::kUnavailable;
}

// Present candidates by corrected p-value (ties by rank), then the rest by rank.
void OrderCandidates(std::vector<IdentifiedCandidate>* candidates) {
  std::stable_sort(candidates->begin(), candidates->end(),
                   [](const IdentifiedCandidate& a, const IdentifiedCandidate& b) {
                     if (a.present != b.present) return a.present;
                     if (a.present && a.log10_p_value != b.log10_p_value) {
                       return a.log10_p_value < b.log10_p_value;
                     }
                     return a.rank < b.rank;
                   });
}

nlohmann::json Number(double x) { return JsonNumber(x); }

}  // namespace

std::string IdentifyReportToJson(const IdentifyOutcome& o, std::string_view suspect_name) {
  nlohmann::json doc;
  doc["kind"] = "identify";
  doc["decision"] = o.present ? "present" : "absent";
  nlohmann::json candidates = nlohmann::json::array();
  for (const IdentifiedCandidate& c : o.candidates) {
    nlohmann::json j;
    j["asset_id"] = c.asset_id;
    j["name"] = c.name;
    j["decision"] = c.present ? "present" : "absent";
    j["p_value"] = Number(c.p_value);
    j["log10_p_value"] = Number(c.log10_p_value);
    j["p_value_uncorrected"] = Number(c.p_value_uncorrected);
    j["rank_score"] = Number(c.rank_score);
    j["registration"] = c.report.registration;
    j["registration_overlap"] = Number(c.report.registration_overlap);
    j["rank"] = c.rank;
    j["tested"] = c.tested;
    j["c_hat"] = Number(c.report.c_hat);
    j["registration_budget_exhausted"] = c.report.registration_budget_exhausted;
    j["note"] = c.note;
    if (c.tested) j["verify_report"] = VerifyReportToJson(c.report);
    candidates.push_back(std::move(j));
  }
  doc["candidates"] = std::move(candidates);
  doc["assets_considered"] = o.assets_considered;
  doc["suspect_name"] = std::string(suspect_name);
  doc["suspect_sha256"] = o.suspect_sha256;
  doc["notes"] = o.notes;
  doc["budget_exhausted"] = o.budget_exhausted;
  doc["ranking_budget_exhausted"] = o.rank_stats.budget_exhausted;
  doc["p_threshold"] = o.p_threshold;
  doc["top_k"] = o.top_k;
  return doc.dump();
}

AssetIndexOptions IdentifyService::DefaultIndexOptions(const ServiceOptions& options) {
  AssetIndexOptions index;
  index.signature = ServerSignatureOptions(options.core_threads);
  index.threads = options.core_threads;
  return index;
}

Result<std::unique_ptr<IdentifyService>> IdentifyService::Create(storage::Escrow* escrow,
                                                                 WorkLimiter* limiter,
                                                                 VerifyService* verify,
                                                                 ServiceOptions options,
                                                                 AssetIndexOptions index_options) {
  PM_ASSIGN_OR_RETURN(AssetIndex index, AssetIndex::Create(index_options));
  return std::unique_ptr<IdentifyService>(new IdentifyService(
      escrow, limiter, verify, std::move(options), std::move(index_options), std::move(index)));
}

IdentifyService::IdentifyService(storage::Escrow* escrow, WorkLimiter* limiter,
                                 VerifyService* verify, ServiceOptions options,
                                 AssetIndexOptions index_options, AssetIndex index)
    : escrow_(escrow),
      limiter_(limiter),
      verify_(verify),
      options_(std::move(options)),
      index_options_(std::move(index_options)),
      index_(std::move(index)) {}

size_t IdentifyService::indexed() const {
  std::shared_lock lock(index_mu_);
  return index_.size();
}

Result<IdentifyOutcome> IdentifyService::Identify(const CallContext& call,
                                                  const IdentifyRequestData& request,
                                                  std::string bytes) {
  PM_RETURN_IF_ERROR(CheckRequest(request));
  PM_ASSIGN_OR_RETURN(CloudFormat format, ResolveCloudFormat(request.format, request.name, bytes));
  IdentifyOutcome out;
  out.top_k = request.top_k;
  out.p_threshold = request.p_threshold;
  out.suspect_sha256 = storage::Sha256Hex(bytes);
  Update update;
  CandidateRepairs repairs;
  {
    // Under a WorkLimiter slot: the suspect's parse (a bad upload is refused
    // before anything else), the index update (which may derive signatures),
    // the ranking and the candidates' tests.
    PM_ASSIGN_OR_RETURN(WorkLimiter::Slot slot,
                        limiter_->Acquire([&] { return call.Cancelled(); }, call.deadline));
    PM_ASSIGN_OR_RETURN(CloudFile suspect,
                        ParseSuspect(call, std::move(bytes), format, options_.max_points));
    out.suspect_points = suspect.cloud().size();
    PM_ASSIGN_OR_RETURN(update, UpdateIndex(call));
    PM_RETURN_IF_ERROR(RankSuspect(call, suspect.cloud(), request.top_k, &out));
    PM_ASSIGN_OR_RETURN(repairs, TestCandidates(call, suspect.cloud(), request, &out));
    OrderCandidates(&out.candidates);
    if (!out.candidates.empty() && out.candidates.front().tested) {
      const IdentifiedCandidate& best = out.candidates.front();
      PM_ASSIGN_OR_RETURN(out.views, report::ViewsOf(best.sample, suspect.cloud(), best.report));
    }
  }
  out.notes.insert(out.notes.begin(), update.notes.begin(), update.notes.end());
  out.present = !out.candidates.empty() && out.candidates.front().present;
  if (call.Cancelled()) return Cancelled("cancelled before recording the claim");
  PM_RETURN_IF_ERROR(Record(call, request.name, update, repairs, &out));
  return out;
}

// Adds the assets the escrow holds and the index does not: one read
// transaction per page of the listing (from the last partial page on), then
// each new asset's signature outside it.
Result<IdentifyService::Update> IdentifyService::UpdateIndex(const CallContext& call) {
  std::lock_guard lock(update_mu_);
  struct Fresh {
    storage::Asset asset;
    std::optional<std::string> signature_blob;
  };
  Update update;
  std::string token = resume_token_;
  bool advance = true;  // every asset before `token` is indexed or named as not indexable
  while (true) {
    std::vector<Fresh> fresh;
    std::string next;
    PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
      storage::ListAssetsOptions list;
      list.page_size = storage::kMaxPageSize;
      list.page_token = token;
      PM_ASSIGN_OR_RETURN(storage::Page<storage::Asset> page, tx.assets().List(list));
      next = std::move(page.next_page_token);
      for (storage::Asset& asset : page.items) {
        if (index_of_.count(asset.id) > 0 || not_indexed_.count(asset.id) > 0) continue;
        Fresh f;
        PM_ASSIGN_OR_RETURN(
            f.signature_blob,
            tx.assets().GetDerived(asset.id, storage::DerivedKind::kIdentifySignature));
        f.asset = std::move(asset);
        fresh.push_back(std::move(f));
      }
      return Status::Ok();
    }));
    for (size_t i = 0; i < fresh.size(); ++i) {
      if (call.Cancelled()) return Cancelled("cancelled while indexing the escrowed assets");
      call.Report("index", static_cast<double>(i) / static_cast<double>(fresh.size()));
      const storage::Asset& asset = fresh[i].asset;
      std::optional<PendingRow> row;
      Result<std::string> note = IndexAsset(asset, fresh[i].signature_blob, &row);
      if (note.ok()) {
        if (row) pending_.push_back(std::move(*row));
        continue;
      }
      const Status& s = note.status();
      if (EndsTheCall(s)) return s;
      const std::string why = BoundMessage(s.ToString(), kNoteErrorBytes);
      if (s.code() == StatusCode::kFailedPrecondition || s.code() == StatusCode::kDataLoss ||
          s.code() == StatusCode::kInvalidArgument) {
        // The asset's shape or escrow: it will not change while we run.
        spdlog::warn("asset {} cannot be indexed for identify: {}", asset.id, why);
        not_indexed_[asset.id] = AssetLabel(asset.id, asset.name) + " is not indexed: " + why;
      } else {
        // Perhaps passing (storage): tried again by the next call.
        spdlog::error("asset {} not indexed for identify, retried next call: {}", asset.id, why);
        update.notes.push_back("asset " + AssetLabel(asset.id, asset.name) +
                               " is not indexed yet (retried by the next call): " + why);
        advance = false;
      }
    }
    if (!fresh.empty()) call.Report("index", 1);
    if (next.empty()) break;
    if (advance) resume_token_ = next;
    token = std::move(next);
  }
  // Derived signatures are noted by the call that records them.
  update.rows = pending_;
  std::vector<std::string> derived;
  for (const PendingRow& row : update.rows) derived.push_back(row.note);
  AppendBounded(
      derived,
      [](size_t n) {
        return "identify signatures of " + std::to_string(n) +
               " more assets derived from their originals";
      },
      &update.notes);
  std::vector<std::string> unindexed;
  for (const auto& [id, why] : not_indexed_) unindexed.push_back("asset " + why);
  AppendBounded(
      unindexed,
      [](size_t n) { return std::to_string(n) + " more assets are not indexed (see the log)"; },
      &update.notes);
  return update;
}

// Adds `asset` to the index from the signature blob its derived row names,
// or, when there is none or it is unreadable, damaged or made with other
// options, from a signature derived from the original (written as a blob;
// *row names it, with the note). Returns that note, or "" when the row's
// signature was used.
Result<std::string> IdentifyService::IndexAsset(const storage::Asset& asset,
                                                const std::optional<std::string>& signature_blob,
                                                std::optional<PendingRow>* row) {
  storage::BlobStore& blobs = escrow_->blobs();
  std::string problem = "missing";
  if (signature_blob) {
    Result<std::string> bytes = blobs.Get(*signature_blob);
    Result<AssetSignature> parsed =
        bytes.ok() ? ParseSignature(*bytes) : Result<AssetSignature>(bytes.status());
    if (parsed.ok()) {
      Status added = AddToIndex(asset, std::move(parsed).value());
      if (added.ok()) return std::string();
      if (added.code() != StatusCode::kInvalidArgument) return added;
      problem = "made with other options";
      spdlog::warn("identify signature blob {} of asset {}: {}", *signature_blob, asset.id,
                   BoundMessage(added.ToString(), kNoteErrorBytes));
    } else {
      problem = "unreadable";
      spdlog::warn("identify signature blob {} of asset {}: {}", *signature_blob, asset.id,
                   BoundMessage(parsed.status().ToString(), kNoteErrorBytes));
    }
  }
  PM_ASSIGN_OR_RETURN(std::string original_bytes,
                      ReadEscrowedBlob(blobs, asset, asset.original_blob, "original"));
  PM_ASSIGN_OR_RETURN(CloudFile original, ParseOriginal(asset, std::move(original_bytes)));
  PM_ASSIGN_OR_RETURN(AssetSignature signature,
                      ComputeAssetSignature(original.cloud().positions, index_options_.signature));
  PM_ASSIGN_OR_RETURN(std::string bytes, SerializeSignature(signature));
  PM_ASSIGN_OR_RETURN(std::string hash, blobs.Put(bytes));
  PM_RETURN_IF_ERROR(AddToIndex(asset, std::move(signature)));
  std::string note =
      "identify signature of asset " + asset.id + " " + problem + ", derived from the original";
  *row = PendingRow{asset.id, hash, note};
  return note;
}

// Under update_mu_ (the caller's): the next dense id is the asset's.
Status IdentifyService::AddToIndex(const storage::Asset& asset, AssetSignature signature) {
  std::unique_lock lock(index_mu_);
  const auto id = static_cast<int64_t>(assets_.size());
  PM_RETURN_IF_ERROR(index_.Add(id, std::move(signature)));
  assets_.push_back({asset.id, asset.name});
  index_of_[asset.id] = id;
  return Status::Ok();
}

// The ranking (shape only) under the shared lock: out->candidates gets the
// best top_k (ranked max(top_k, 5)), out->assets_considered the index size.
// A suspect too degenerate to rank, or nothing alike, leaves no candidate and
// a note.
Status IdentifyService::RankSuspect(const CallContext& call, const PointCloud& suspect, int top_k,
                                    IdentifyOutcome* out) {
  Progress progress{
      .report = [&](std::string_view stage, double f) { call.Report(stage, f); },
      .cancelled = [&] { return call.Cancelled(); },
  };
  std::shared_lock lock(index_mu_);
  out->assets_considered = static_cast<int64_t>(index_.size());
  Result<std::vector<IdentifyCandidate>> ranked = index_.Rank(
      suspect.positions, std::max(top_k, kDefaultIdentifyTopK), progress, &out->rank_stats);
  out->budget_exhausted = out->rank_stats.budget_exhausted;
  if (!ranked.ok()) {
    if (ranked.status().code() != StatusCode::kFailedPrecondition) return ranked.status();
    out->notes.push_back("the suspect cannot be compared by shape: " +
                         BoundMessage(ranked.status().message(), kNoteErrorBytes));
  }
  if (ranked.ok()) {
    for (const IdentifyCandidate& c : *ranked) {
      if (static_cast<int>(out->candidates.size()) == top_k) break;
      const IndexedAsset& asset = assets_.at(static_cast<size_t>(c.asset_id));
      IdentifiedCandidate candidate;
      candidate.asset_id = asset.id;
      candidate.name = asset.name;
      candidate.rank = static_cast<int>(out->candidates.size()) + 1;
      candidate.rank_score = c.score;
      if (c.fit_points > 0) candidate.pose = c.transform;
      out->candidates.push_back(std::move(candidate));
    }
  }
  if (out->candidates.empty()) {
    out->notes.push_back(out->assets_considered == 0
                             ? "no escrowed asset resembles the suspect: no asset is indexed"
                             : "no escrowed asset resembles the suspect");
  }
  return Status::Ok();
}

// The watermark test of the candidates (VerifyService::CheckAsset on the one
// parsed suspect) in the two passes the header describes, corrected for two
// tests per asset considered. Candidates are tested side by side, the call's
// core threads shared among them. A candidate whose test fails is left
// untested with a note; the call goes on.
Result<IdentifyService::CandidateRepairs> IdentifyService::TestCandidates(
    const CallContext& call, const PointCloud& suspect, const IdentifyRequestData& request,
    IdentifyOutcome* out) {
  CandidateRepairs repairs;
  const size_t count = out->candidates.size();
  if (count == 0) return repairs;
  const int threads = EffectiveThreads(options_.core_threads, std::numeric_limits<int>::max());
  const int side_by_side = EffectiveThreads(threads, count);
  CheckOptions options;
  options.p_threshold = request.p_threshold;
  options.threads = std::max(1, threads / side_by_side);
  std::vector<std::optional<Result<AssetCheck>>> checks(count);
  std::atomic<size_t> done{0};
  call.Report("verify", 0);
  Progress stop;
  stop.cancelled = [&] { return call.Cancelled(); };
  // pass 0: the ranking's pose alone; pass 1: the full registration search,
  // blind to that pose (a wrong pose that fits a symmetric shape well would
  // otherwise hold its place against the search's answer).
  const auto test = [&](const std::vector<size_t>& which, int pass) -> Status {
    return ParallelFor(
        which.size(), EffectiveThreads(side_by_side, which.size()),
        [&](size_t k) -> Status {
          const size_t i = which[k];
          const std::string& asset_id = out->candidates[i].asset_id;
          CheckOptions mine = options;
          if (pass == 0) {
            mine.registration_hint = out->candidates[i].pose;
          } else if (!out->candidates[i].pose) {
            mine.registration_budget_seconds = kUnconfirmedBudgetSeconds;
          }
          checks[i].emplace(verify_->CheckAsset(call, asset_id, suspect, mine));
          call.Report("verify", static_cast<double>(++done) / static_cast<double>(2 * count),
                      "candidate " + asset_id + " tested");
          // Only the end of the call stops the others.
          return EndsTheCall(checks[i]->status()) ? checks[i]->status() : Status::Ok();
        },
        stop);
  };
  const auto corrected = [&](const VerifyReport& r) {
    return SidakCorrection(r.p_value, r.log10_p_value,
                           kTestsPerAsset * std::max<int64_t>(1, out->assets_considered));
  };
  // First a quick test of every candidate the ranking found a pose for, by
  // that pose alone (a wrong candidate then costs one ICP, not a search).
  // Only when none is present, the best ranked get the full search (those
  // without a pose, no descriptor consensus and rarely the source, with a
  // shorter budget). An asset may so be tested twice: the correction counts
  // two tests per asset considered.
  std::vector<size_t> posed, searched;
  for (size_t i = 0; i < count; ++i) {
    if (i < kFullSearchCandidates) searched.push_back(i);
    if (out->candidates[i].pose) posed.push_back(i);
  }
  PM_RETURN_IF_ERROR(test(posed, 0));
  std::optional<size_t> found;
  for (const size_t i : posed) {
    const Result<AssetCheck>& check = *checks[i];
    if (check.ok() && corrected(check->report).p_value <= request.p_threshold) {
      found = i;
      break;
    }
  }
  if (!found) PM_RETURN_IF_ERROR(test(searched, 1));
  const std::string search_rule = "the full registration search is for the " +
                                  std::to_string(kFullSearchCandidates) + " best ranked";
  for (size_t i = 0; i < count; ++i) {
    IdentifiedCandidate& c = out->candidates[i];
    if (!checks[i]) {
      c.note =
          found ? "not tested: candidate " +
                      AssetLabel(out->candidates[*found].asset_id, out->candidates[*found].name) +
                      " is present and the shape ranking found no pose for this one"
                : "not tested: the shape ranking found no pose for this one and " + search_rule;
      continue;
    }
    if (!found && i >= kFullSearchCandidates) {
      c.note = "tested by the shape ranking's pose only: " + search_rule;
    }
    Result<AssetCheck>& check = *checks[i];
    if (!check.ok()) {
      const std::string why = BoundMessage(check.status().ToString(), kNoteErrorBytes);
      const bool ours = check.status().code() == StatusCode::kDataLoss ||
                        check.status().code() == StatusCode::kInternal;
      spdlog::log(ours ? spdlog::level::err : spdlog::level::warn,
                  "identify: candidate asset {} not tested: {}", c.asset_id, why);
      c.note = "not tested: " + why;
      out->notes.push_back("candidate " + AssetLabel(c.asset_id, c.name) + " " + c.note);
      continue;
    }
    c.tested = true;
    c.report = std::move(check->report);
    c.sample = std::move(check->sample);
    c.eigen_cache_used = check->eigen_cache_used;
    c.p_value_uncorrected = c.report.p_value;
    const CorrectedPValue p = corrected(c.report);
    c.p_value = p.p_value;
    c.log10_p_value = p.log10_p_value;
    c.present = c.p_value <= request.p_threshold;
    out->budget_exhausted = out->budget_exhausted || c.report.registration_budget_exhausted;
    for (const std::string& note : check->notes) out->notes.push_back(c.asset_id + ": " + note);
    repairs.emplace_back(c.asset_id, std::move(check->repairs));
  }
  return repairs;
}

// One transaction: the claim (when there is a candidate), the derived
// signature rows, the candidates' repairs and the audit entry. Sets
// out->report_json, claim_id and time_us.
Status IdentifyService::Record(const CallContext& call, std::string_view suspect_name,
                               const Update& update, const CandidateRepairs& repairs,
                               IdentifyOutcome* out) {
  call.Report("store", 0);
  out->report_json = IdentifyReportToJson(*out, suspect_name);
  std::optional<storage::NewClaim> claim;
  std::string result = std::string("OK ") + (out->present ? "present" : "absent");
  if (!out->candidates.empty()) {
    const IdentifiedCandidate& best = out->candidates.front();
    storage::NewClaim c;
    c.asset_id = best.asset_id;
    c.caller = call.caller.token_id;
    c.suspect_sha256 = out->suspect_sha256;
    c.decision = out->present ? storage::Decision::kPresent : storage::Decision::kAbsent;
    c.p_value = std::isfinite(best.p_value) ? std::clamp(best.p_value, 0.0, 1.0) : 1.0;
    c.c_hat = std::isfinite(best.report.c_hat) ? best.report.c_hat : 0.0;
    c.report_json = out->report_json;
    c.registration_method = best.report.registration;
    claim = std::move(c);
    result += " asset " + best.asset_id + "; " + std::to_string(out->candidates.size()) +
              " candidates among " + std::to_string(out->assets_considered) + " assets";
  } else {
    result += "; no candidate among " + std::to_string(out->assets_considered) + " assets";
  }
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(RequireNotRevoked(tx, call.caller));  // no claim for a revoked token
    std::string object;
    std::optional<storage::Claim> recorded;
    if (claim) {
      PM_ASSIGN_OR_RETURN(recorded, tx.claims().Record(*claim));
      out->claim_id = recorded->id;
      out->time_us = recorded->created_at_us;
      object = recorded->id;
    }
    for (const PendingRow& row : update.rows) {
      PM_RETURN_IF_ERROR(tx.assets().PutDerived(
          row.asset_id, storage::DerivedKind::kIdentifySignature, row.blob_hash));
    }
    for (const auto& [asset_id, asset_repairs] : repairs) {
      PM_RETURN_IF_ERROR(
          RecordRepairs(tx, asset_id, asset_repairs, options_.basis_cache_budget_bytes));
    }
    PM_ASSIGN_OR_RETURN(storage::AuditEntry entry,
                        tx.audit().Append({call.caller.token_id, "Identify", object, result}));
    if (!recorded) {
      out->time_us = entry.time_us;
      return Status::Ok();
    }
    PM_ASSIGN_OR_RETURN(storage::Asset asset, tx.assets().Get(recorded->asset_id));
    return SignClaim(tx, {.kind = "identify",
                          .claim = &*recorded,
                          .audit = &entry,
                          .asset = &asset,
                          .suspect_name = std::string(suspect_name),
                          .suspect_points = out->suspect_points,
                          .suspect_sha256 = out->suspect_sha256,
                          .p_threshold = out->p_threshold,
                          .result_json = out->report_json,
                          .views = out->views});
  }));
  if (!update.rows.empty()) {
    std::lock_guard lock(update_mu_);
    std::erase_if(pending_, [&](const PendingRow& p) {
      return std::any_of(update.rows.begin(), update.rows.end(), [&](const PendingRow& r) {
        return r.asset_id == p.asset_id && r.blob_hash == p.blob_hash;
      });
    });
  }
  call.Report("store", 1);
  return Status::Ok();
}

}  // namespace pointmark::server
