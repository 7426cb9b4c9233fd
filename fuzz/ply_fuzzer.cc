// Fuzz target: the PLY reader (CloudFile::Parse) and its round trip.
#include "fuzz/cloud_oracle.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  pointmark::fuzz::CheckCloudRoundTrip(data, size, pointmark::CloudFormat::kPly);
  return 0;
}
