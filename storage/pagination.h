// Keyset pagination shared by the list calls of the stores.
//
// Page tokens are opaque to clients: base64url of "<kind>:<last seq>", where
// seq is the row's monotonically increasing internal sequence number. Rows
// inserted while a client pages appear on later pages only (they have larger
// seq), so a scan sees every row that existed at its start exactly once.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "storage/database.h"

namespace pointmark::storage {

inline constexpr int kDefaultPageSize = 50;
inline constexpr int kMaxPageSize = 1000;

template <typename T>
struct Page {
  std::vector<T> items;
  std::string next_page_token;  // empty on the last page
};

// page_size 0 -> kDefaultPageSize; above kMaxPageSize -> kMaxPageSize;
// negative -> kInvalidArgument.
Result<int> EffectivePageSize(int page_size);

std::string EncodePageToken(std::string_view kind, int64_t last_seq);
// "" -> 0 (start). A token of another kind or garbage -> kInvalidArgument.
Result<int64_t> DecodePageToken(std::string_view kind, std::string_view token);

// Steps `st` (whose query selects `seq` in column 0, ordered by seq, with
// LIMIT page_size + 1) and collects up to page_size rows with read_row(st).
// The extra row only tells whether another page exists; then the page's
// token resumes after the last collected seq.
template <typename T, typename ReadRowFn>
Result<Page<T>> CollectPage(Statement& st, int page_size, std::string_view kind,
                            ReadRowFn read_row) {
  Page<T> page;
  int64_t last_seq = 0;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    if (static_cast<int>(page.items.size()) == page_size) {
      page.next_page_token = EncodePageToken(kind, last_seq);
      break;
    }
    last_seq = st.ColumnInt64(0);
    page.items.push_back(read_row(st));
  }
  return page;
}

}  // namespace pointmark::storage
