#include "server/heap_release.h"

#include <malloc.h>

#include <cstdlib>
#include <string>

namespace pointmark::server {

int LimitMallocArenas(int arenas) {
  if (const char* env = std::getenv("MALLOC_ARENA_MAX"); env != nullptr && *env != '\0') {
    return std::atoi(env);
  }
  if (arenas < 1) arenas = 1;
  return mallopt(M_ARENA_MAX, arenas) == 1 ? arenas : 0;
}

void ReleaseFreedHeap() { malloc_trim(0); }

}  // namespace pointmark::server
