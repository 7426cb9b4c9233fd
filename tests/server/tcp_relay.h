// A TCP relay on loopback between a test's gRPC channel and the real server,
// for network faults the server must survive. It forwards bytes both ways
// until Freeze(); from then on it reads nothing, so the client looks dead to
// the server: the kernel keeps the connection open, but no HTTP/2 ping is
// answered. It counts the connections the server closed.
//
// Thread safety: every method may be called from any thread; one background
// thread does the relaying.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

namespace pointmark::server::testing {

class TcpRelay {
 public:
  // Listens on 127.0.0.1 (a free port) and relays to 127.0.0.1:target_port.
  explicit TcpRelay(int target_port) : target_port_(target_port) {
    listen_fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in addr = Loopback(0);
    if (listen_fd_ < 0 || bind(listen_fd_, Sockaddr(&addr), sizeof addr) != 0 ||
        listen(listen_fd_, 8) != 0 || pipe(wake_) != 0) {
      return;
    }
    socklen_t len = sizeof addr;
    getsockname(listen_fd_, Sockaddr(&addr), &len);
    port_ = ntohs(addr.sin_port);
    thread_ = std::thread([this] { Run(); });
  }
  ~TcpRelay() {
    stop_ = true;
    if (thread_.joinable()) {
      (void)!write(wake_[1], "x", 1);
      thread_.join();
    }
    for (int fd : {listen_fd_, wake_[0], wake_[1]}) {
      if (fd >= 0) close(fd);
    }
  }
  TcpRelay(const TcpRelay&) = delete;
  TcpRelay& operator=(const TcpRelay&) = delete;

  bool ok() const { return port_ != 0; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  // From now on no byte is read from either side, of current or new connections.
  void Freeze() {
    frozen_ = true;
    (void)!write(wake_[1], "x", 1);
  }
  int accepted() const { return accepted_; }
  int closed_by_server() const { return closed_by_server_; }
  // Waits until the server has closed `n` connections; false after `timeout`.
  bool WaitClosedByServer(int n, std::chrono::milliseconds timeout) const {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (closed_by_server_ < n) {
      if (std::chrono::steady_clock::now() > until) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return true;
  }

 private:
  struct Pair {
    int client = -1;
    int server = -1;
  };

  static sockaddr_in Loopback(int port) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return a;
  }
  static sockaddr* Sockaddr(sockaddr_in* a) { return reinterpret_cast<sockaddr*>(a); }

  // Copies what `from` has to `to`; false when `from` reached its end or failed.
  static bool Forward(int from, int to) {
    char buf[64 << 10];
    const ssize_t n = read(from, buf, sizeof buf);
    if (n <= 0) return false;
    for (ssize_t done = 0; done < n;) {
      const ssize_t w = write(to, buf + done, static_cast<size_t>(n - done));
      if (w <= 0) return false;
      done += w;
    }
    return true;
  }

  void Run() {
    std::vector<Pair> pairs;
    while (!stop_) {
      const bool frozen = frozen_;
      std::vector<pollfd> fds = {{listen_fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
      for (const Pair& p : pairs) {
        // Frozen, only the server's close is watched (POLLRDHUP needs no read).
        fds.push_back({p.client, static_cast<short>(frozen ? 0 : POLLIN), 0});
        fds.push_back({p.server, static_cast<short>(frozen ? POLLRDHUP : POLLIN | POLLRDHUP), 0});
      }
      if (poll(fds.data(), fds.size(), 1000) < 0) continue;
      if (fds[1].revents & POLLIN) {
        char drain[16];
        (void)!read(wake_[0], drain, sizeof drain);
      }
      // Regression (ASan): a pair accepted now has no pollfd in this round;
      // only the pairs polled are looked at, the new one is kept as is.
      const size_t polled = pairs.size();
      if (fds[0].revents & POLLIN) Accept(pairs);
      std::vector<Pair> kept(pairs.begin() + static_cast<std::ptrdiff_t>(polled), pairs.end());
      for (size_t i = 0; i < polled; ++i) {
        const Pair& p = pairs[i];
        const short from_client = fds[2 + 2 * i].revents;
        const short from_server = fds[3 + 2 * i].revents;
        bool open = true;
        if (frozen) {
          if (from_server & (POLLRDHUP | POLLHUP | POLLERR)) {
            ++closed_by_server_;
            open = false;
          } else if (from_client & (POLLHUP | POLLERR)) {
            open = false;  // else poll would report it again at once, forever
          }
        } else {
          if (from_server & (POLLIN | POLLHUP | POLLERR) && !Forward(p.server, p.client)) {
            ++closed_by_server_;
            open = false;
          }
          if (open && from_client & (POLLIN | POLLHUP | POLLERR) && !Forward(p.client, p.server)) {
            open = false;
          }
        }
        if (open) {
          kept.push_back(p);
        } else {
          close(p.client);
          close(p.server);
        }
      }
      pairs.swap(kept);
    }
    for (const Pair& p : pairs) {
      close(p.client);
      close(p.server);
    }
  }

  void Accept(std::vector<Pair>& pairs) {
    Pair p;
    p.client = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (p.client < 0) return;
    p.server = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in target = Loopback(target_port_);
    if (p.server < 0 || connect(p.server, Sockaddr(&target), sizeof target) != 0) {
      close(p.client);
      if (p.server >= 0) close(p.server);
      return;
    }
    ++accepted_;
    pairs.push_back(p);
  }

  int target_port_;
  int listen_fd_ = -1;
  int wake_[2] = {-1, -1};
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<bool> frozen_{false};
  std::atomic<int> accepted_{0};
  std::atomic<int> closed_by_server_{0};
  std::thread thread_;
};

}  // namespace pointmark::server::testing
