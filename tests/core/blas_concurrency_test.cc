// Parallel patch solves share one BLAS library: the result must not depend on
// which OpenBLAS build is loaded or on how many patches run at once.
#include <gtest/gtest.h>

#include <string>

#include "core/io/cloud_io.h"
#include "core/watermark.h"

namespace pointmark {
namespace {

// Regression: with Debian's sequential OpenBLAS (libopenblas0-serial), two
// patches solved at once broke each other's BLAS calls, and Embed failed with
// "Lanczos for 218 eigenpairs of a block of 2177 used the whole space, yet the
// residual is 9.0". The default (threaded) library never showed it, so
// tests/CMakeLists.txt registers this test a second time with the sequential
// library when it is installed (LD_LIBRARY_PATH=.../openblas-serial).
TEST(BlasConcurrencyTest, RegressionSequentialOpenBlasBrokeParallelPatchSolves) {
  // The bunny with the default 56/3/10: 16 patches of about 2,180 points,
  // where the failure was seen (a smooth generated sheet did not show it).
  auto file = ReadCloudFile(std::string(POINTMARK_FIXTURES) + "/bunny.ply");
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  const PointCloud& cloud = file->cloud();
  const WatermarkParams params;
  EmbedOptions parallel;
  parallel.threads = 2;
  parallel.copy_nonce = CopyNonce{1};  // the same copy both ways
  // Bases streamed out, as the lab CLI and the server do: without a sink
  // (bases kept in the record) the failure did not show.
  parallel.basis_sink = [](size_t, PatchBasis) { return Status::Ok(); };
  EmbedOptions serial;
  serial.threads = 1;
  serial.copy_nonce = parallel.copy_nonce;
  for (int run = 0; run < 2; ++run) {
    auto two = Embed(cloud, "key", params, parallel);
    ASSERT_TRUE(two.ok()) << "run " << run << ": " << two.status().ToString();
    auto one = Embed(cloud, "key", params, serial);
    ASSERT_TRUE(one.ok()) << one.status().ToString();
    EXPECT_EQ(two->marked.positions, one->marked.positions) << "run " << run;
  }
}

}  // namespace
}  // namespace pointmark
