// Shared helpers of the server tests: temporary directories, small generated
// clouds, and an escrow with a key and one token per role.
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>

#include <Eigen/Core>
#include <cmath>
#include <filesystem>
#include <memory>
#include <random>
#include <string>

#include "core/geometry/point_cloud.h"
#include "core/io/cloud_io.h"
#include "core/watermark.h"
#include "server/admin_services.h"
#include "server/call_context.h"
#include "storage/escrow.h"
#include "tests/core/test_clouds.h"

namespace pointmark::server::testing {

using ::pointmark::testing::FixturePath;

// A fresh directory under $TMPDIR, removed with everything in it.
class TempDir {
 public:
  TempDir() {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "pointmark-server-test-XXXXXX").string();
    char* made = mkdtemp(pattern.data());
    EXPECT_NE(made, nullptr);
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// `n` points on the smooth surface z = 0.15 sin(3x) cos(2y) over [0,1]^2,
// jittered grid positions (fixed seed), so every kNN graph is well shaped.
inline PointCloud SmoothSurface(int n, uint32_t seed = 7, double phase = 0) {
  PointCloud cloud;
  cloud.positions.resize(n, 3);
  int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  for (int i = 0; i < n; ++i) {
    double x = (i % side + 0.5 + jitter(rng)) / side;
    double y = (i / side + 0.5 + jitter(rng)) / side;
    cloud.positions.row(i) << x, y, 0.15 * std::sin(3 * x + phase) * std::cos(2 * y);
  }
  return cloud;
}

inline std::string SmoothSurfacePly(int n, uint32_t seed = 7, double phase = 0) {
  Result<std::string> bytes = SerializeNewCloud(SmoothSurface(n, seed, phase), CloudFormat::kPly);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

// `n` points of a closed bumpy surface whose shape depends on `seed`
// (testing::BumpyBlob): distinct assets for identification, as PLY.
inline std::string BumpyBlobPly(int n, uint32_t seed) {
  PointCloud cloud;
  cloud.positions = pointmark::testing::BumpyBlob(n, seed);
  Result<std::string> bytes = SerializeNewCloud(cloud, CloudFormat::kPly);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

// A suspect as found in the wild, as PLY: the cloud in `ply` cut by a random
// half-space to `keep` of its points, then moved by a random similarity
// (any rotation, scale 0.5-2, translation of a few units), all from `seed`.
inline std::string CroppedAndMovedPly(const std::string& ply, double keep, uint32_t seed) {
  Result<CloudFile> file = CloudFile::Parse(ply, CloudFormat::kPly);
  EXPECT_TRUE(file.ok()) << file.status().ToString();
  if (!file.ok()) return {};
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0, 1);
  const Eigen::Vector3d direction(normal(rng), normal(rng), normal(rng));
  const Eigen::MatrixX3d kept =
      pointmark::testing::CropAlong(file->cloud().positions, direction, 1 - keep);
  const AffineTransform move = pointmark::testing::RandomSimilarity(rng, 0.5, 2);
  PointCloud moved;
  moved.positions = move.Apply(kept);
  Result<std::string> bytes = SerializeNewCloud(moved, CloudFormat::kPly);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

// Small and fast: a_min = u*c*w = 10*3*16 = 480 points per patch.
inline WatermarkParams SmallParams() {
  WatermarkParams p;
  p.bits = 16;
  p.chip_rate = 3;
  p.freq_usage = 10;
  return p;
}

// An escrow in a temp dir with key "default" and one token per role.
class EscrowFixture {
 public:
  EscrowFixture() {
    auto master = storage::MasterKey::FromBytes(std::string(32, '\x5a'));
    EXPECT_TRUE(master.ok());
    storage::EscrowOptions options;
    options.data_dir = dir_.path() + "/escrow";
    auto escrow = storage::Escrow::Open(options, *master);
    EXPECT_TRUE(escrow.ok()) << escrow.status().ToString();
    escrow_ = std::move(escrow).value();
    Status s = escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
      PM_RETURN_IF_ERROR(tx.keys().Create("default").status());
      PM_RETURN_IF_ERROR(tx.audit().Append({"test", "CreateKey", "default:1", "OK"}).status());
      PM_RETURN_IF_ERROR(tx.evidence_keys().Rotate().status());  // claims are signed
      PM_RETURN_IF_ERROR(
          tx.audit().Append({"test", "CreateEvidenceKey", "evidence:1", "OK"}).status());
      for (storage::Role role :
           {storage::Role::kPipeline, storage::Role::kLegal, storage::Role::kAdmin}) {
        PM_ASSIGN_OR_RETURN(storage::NewToken t, tx.tokens().Create("test", role));
        PM_RETURN_IF_ERROR(tx.audit().Append({"test", "CreateToken", t.info.id, "OK"}).status());
        principals_[static_cast<int>(role)] = {t.info.id, role};
        secrets_[static_cast<int>(role)] = t.token;
      }
      return Status::Ok();
    });
    EXPECT_TRUE(s.ok()) << s.ToString();
  }

  storage::Escrow* escrow() { return escrow_.get(); }
  const std::string& dir() const { return dir_.path(); }
  CallContext Call(storage::Role role) const {
    CallContext call;
    call.caller = principals_[static_cast<int>(role)];
    return call;
  }
  const std::string& Secret(storage::Role role) const { return secrets_[static_cast<int>(role)]; }

  int64_t AssetCount() {
    int64_t n = -1;
    Status s = escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
      PM_ASSIGN_OR_RETURN(n, tx.db().QueryInt64("SELECT COUNT(*) FROM assets"));
      return Status::Ok();
    });
    EXPECT_TRUE(s.ok()) << s.ToString();
    return n;
  }

 private:
  TempDir dir_;
  std::unique_ptr<storage::Escrow> escrow_;
  storage::Principal principals_[3];
  std::string secrets_[3];
};

// A ListClaims query for one asset and decision ("" = any), `page_size` rows a page.
inline ClaimQuery Query(std::string asset_id, std::string decision, int page_size) {
  ClaimQuery q;
  q.asset_id = std::move(asset_id);
  q.decision = std::move(decision);
  q.page_size = page_size;
  return q;
}

}  // namespace pointmark::server::testing
