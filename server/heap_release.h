// How the server keeps glibc's allocator from holding memory it freed.
//
// glibc gives threads their own arenas (up to 8 x cores) and keeps freed
// pages in them. Under the 50-client load test (docs/load.md) that alone
// raised peak RSS to 2.4x the budget the server reserves for: every gRPC
// thread that ever parsed an upload kept its arena's high-water mark. The
// server therefore caps the arenas at start and gives freed pages back to the
// OS each time a heavy step ends.
//
// Thread safety: LimitMallocArenas before threads start; ReleaseFreedHeap
// from any thread.
#pragma once

namespace pointmark::server {

// Caps glibc's arenas at `arenas` (>= 1) unless MALLOC_ARENA_MAX is set in the
// environment, which wins. Returns the cap in force (0: glibc's default).
int LimitMallocArenas(int arenas);

// Returns the free pages of every arena to the OS (malloc_trim). It walks
// every arena, so the server calls it once per heavy step, not per chunk.
void ReleaseFreedHeap();

}  // namespace pointmark::server
