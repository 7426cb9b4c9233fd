// Cancels calls the server should not wait for: an upload whose client has
// sent nothing for `upload_idle` (a stalled or malicious client would
// otherwise hold a stream slot and its budget forever), and any call running
// longer than `max_call`, whatever deadline its client set (or none).
//
//   CallWatchdog watchdog({.upload_idle = 60s, .max_call = 3600s});
//   CallWatchdog::Watch watch = watchdog.Register(context, "Embed");
//   while (stream->Read(&m)) { watch.Touch(); ... }
//   watch.UploadDone();
//
// The watchdog's thread checks every `tick` and calls ServerContext::
// TryCancel, which gRPC allows from any thread; the handler then sees
// IsCancelled() and its blocking Read returns. The reason is logged.
//
// Thread safety: thread-safe. A Watch belongs to its call's handler thread.
#pragma once

#include <grpcpp/server_context.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace pointmark::server {

struct CallWatchdogOptions {
  // An upload with no message for this long is cancelled. Default 60 s.
  std::chrono::milliseconds upload_idle{60'000};
  // Any call running this long is cancelled. Default 1 hour.
  std::chrono::milliseconds max_call{3'600'000};
  // How often the watchdog looks. Default 250 ms.
  std::chrono::milliseconds tick{250};
};

class CallWatchdog {
 public:
  explicit CallWatchdog(CallWatchdogOptions options = {});
  ~CallWatchdog();
  CallWatchdog(const CallWatchdog&) = delete;
  CallWatchdog& operator=(const CallWatchdog&) = delete;

  class Watch {
   public:
    Watch() = default;  // watches nothing
    Watch(Watch&& other) noexcept;
    Watch& operator=(Watch&& other) noexcept;
    ~Watch();
    void Touch();       // a message arrived
    void UploadDone();  // the upload ended; from now on only max_call applies

   private:
    friend class CallWatchdog;
    Watch(CallWatchdog* owner, uint64_t id) : owner_(owner), id_(id) {}
    CallWatchdog* owner_ = nullptr;
    uint64_t id_ = 0;
  };

  // Starts watching `context` (not owned; must outlive the Watch) as an upload.
  Watch Register(grpc::ServerContext* context, std::string rpc);
  // Calls cancelled so far.
  int64_t cancelled() const;

 private:
  struct Entry {
    grpc::ServerContext* context;
    std::string rpc;
    std::chrono::steady_clock::time_point start, last;
    bool uploading = true;
    bool cancelled = false;
  };
  void Loop();
  void Touch(uint64_t id, bool upload_done);
  void Unregister(uint64_t id);

  const CallWatchdogOptions options_;
  mutable std::mutex mu_;
  std::condition_variable wake_;
  bool stop_ = false;
  uint64_t next_id_ = 1;
  int64_t cancelled_ = 0;
  std::map<uint64_t, Entry> entries_;
  std::thread thread_;
};

}  // namespace pointmark::server
