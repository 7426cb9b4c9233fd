#include "client/interrupt.h"

#include <csignal>

#include <chrono>

namespace pointmark::client {
namespace {

volatile std::sig_atomic_t g_signalled = 0;
struct sigaction g_old_int, g_old_term;

extern "C" void OnSignal(int) { g_signalled = 1; }

}  // namespace

CancelOnInterrupt::CancelOnInterrupt(grpc::ClientContext* context) {
  g_signalled = 0;
  struct sigaction sa = {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &g_old_int);
  sigaction(SIGTERM, &sa, &g_old_term);
  // The handler may only set a flag; this thread turns it into a cancellation.
  // Polling every 50 ms is invisible to a user and costs nothing measurable.
  watcher_ = std::thread([this, context] {
    while (!stop_.load()) {
      if (g_signalled) {
        context->TryCancel();
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
}

CancelOnInterrupt::~CancelOnInterrupt() {
  stop_.store(true);
  watcher_.join();
  sigaction(SIGINT, &g_old_int, nullptr);
  sigaction(SIGTERM, &g_old_term, nullptr);
}

bool CancelOnInterrupt::interrupted() const { return g_signalled != 0; }

}  // namespace pointmark::client
