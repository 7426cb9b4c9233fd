// Runs a fuzz target's LLVMFuzzerTestOneInput on files, without libFuzzer:
// how CI replays the committed corpus (and every crash found) under the
// ordinary compilers and sanitizers.
//
//   NAME_replay FILE_OR_DIR...
//
// Exit status: 0 when every input ran (a violated property aborts), 2 when a
// path cannot be read or nothing was found to run.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {

bool RunFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "%s: cannot be read\n", path.c_str());
    return false;
  }
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  size_t ran = 0;
  for (int i = 1; i < argc; ++i) {
    std::error_code ec;
    const std::filesystem::path root = argv[i];
    std::vector<std::filesystem::path> files;
    if (std::filesystem::is_directory(root, ec)) {
      for (const auto& entry : std::filesystem::recursive_directory_iterator(root, ec)) {
        if (entry.is_regular_file()) files.push_back(entry.path());
      }
    } else {
      files.push_back(root);
    }
    std::sort(files.begin(), files.end());  // the same order on every run
    for (const auto& file : files) {
      if (!RunFile(file)) return 2;
      ++ran;
    }
  }
  if (ran == 0) {
    std::fprintf(stderr, "no inputs found in the paths given\n");
    return 2;
  }
  std::printf("%zu inputs ran\n", ran);
  return 0;
}
