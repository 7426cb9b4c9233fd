// Output formatting: protobuf messages as nlohmann::ordered_json (the --json output)
// and as indented "key: value" text (the default output).
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include <google/protobuf/message.h>
#include <google/protobuf/timestamp.pb.h>
#include <nlohmann/json.hpp>

namespace pointmark::client {

// Every field of `message`, in declaration order, under its proto name ("asset_id"), including
// fields at their default value, so consumers see a stable set of keys. 64-bit
// integers stay numbers, enums become their names, Timestamps RFC 3339
// strings (null when unset), other unset messages null, bytes base64.
// Of a oneof, only the member that is set appears.
nlohmann::ordered_json ToJson(const google::protobuf::Message& message);

// "2024-05-01T12:00:00Z", or "" for an unset (zero) timestamp.
std::string FormatTimestamp(const google::protobuf::Timestamp& time);

// Parses RFC 3339 ("2024-05-01T12:00:00Z", offsets allowed) or a bare date
// ("2024-05-01", meaning midnight UTC). False on anything else.
bool ParseTimestamp(const std::string& text, google::protobuf::Timestamp* time);

// Writes a JSON object as "key: value" lines, nested objects indented and
// arrays of objects as "- " items. Null values are skipped.
void PrintText(std::ostream& out, const nlohmann::ordered_json& value, int indent = 0);

// Writes an aligned table: one row per object in `rows`, one column per key.
void PrintTable(std::ostream& out, const nlohmann::ordered_json& rows,
                const std::vector<std::string>& columns);

}  // namespace pointmark::client
