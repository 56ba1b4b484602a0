#include "capture/control_socket.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "io/error.hpp"

namespace hisc::capture {

namespace {

constexpr size_t kMaxRequest = 256;

sockaddr_un unix_address(const std::string& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  if (path.size() >= sizeof a.sun_path) throw file_error(path, "control socket path too long");
  std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
  return a;
}

int connect_to(const std::string& path) {
  const sockaddr_un a = unix_address(path);
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  if (connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

void send_all(int fd, const std::string& text) {
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = send(fd, text.data() + done, text.size() - done, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    done += size_t(n);
  }
}

// Reads up to a newline (or `limit` bytes, or the end); false on timeout.
bool read_line(int fd, std::string& out, size_t limit, int timeout_ms) {
  char buf[4096];
  while (out.find('\n') == std::string::npos && out.size() < limit) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, timeout_ms) <= 0) return false;
    const ssize_t n = read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    out.append(buf, size_t(n));
  }
  const auto nl = out.find('\n');
  if (nl != std::string::npos) out.resize(nl);
  return true;
}

}  // namespace

std::string control_answer(const ControlHandlers& h, const std::string& command) {
  nlohmann::json answer;
  if (command == "start") {
    const std::string why = h.start();
    answer = why.empty() ? nlohmann::json{{"ok", true}} : nlohmann::json{{"ok", false}, {"error", why}};
  } else if (command == "stop") {
    h.stop();
    answer = {{"ok", true}};
  } else if (command == "status") {
    answer = {{"ok", true}};
  } else {
    return nlohmann::json{{"ok", false}, {"error", "unknown command \"" + command.substr(0, 40) + "\""}}.dump();
  }
  answer["status"] = h.status();
  return answer.dump();
}

ControlServer::ControlServer(const std::string& path, ControlHandlers handlers)
    : path_(path), handlers_(std::move(handlers)) {
  const sockaddr_un a = unix_address(path);
  const int other = connect_to(path);
  if (other >= 0) {
    close(other);
    throw file_error(path, "another hisc-capture is already running on this control socket");
  }
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  unlink(path.c_str());  // a stale socket of a daemon that died
  fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0 || bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 || listen(fd_, 8) != 0) {
    const std::string why = std::strerror(errno);
    if (fd_ >= 0) close(fd_);
    throw file_error(path, "cannot listen as the control socket: " + why);
  }
  if (pipe2(wake_, O_CLOEXEC) != 0) throw file_error(path, "no pipe");
  thread_ = std::thread([this] { run(); });
}

ControlServer::~ControlServer() {
  if (write(wake_[1], "x", 1) < 0) {
  }
  thread_.join();
  close(fd_);
  close(wake_[0]);
  close(wake_[1]);
  unlink(path_.c_str());
}

void ControlServer::run() {
  for (;;) {
    pollfd p[2] = {{fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
    if (poll(p, 2, -1) < 0) {
      if (errno == EINTR) continue;
      return;
    }
    if (p[1].revents) return;
    if (!(p[0].revents & POLLIN)) continue;
    const int client = accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (client < 0) continue;
    serve(client);
    close(client);
  }
}

void ControlServer::serve(int client) {
  std::string line;
  if (!read_line(client, line, kMaxRequest, 2000)) return;
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
  send_all(client, control_answer(handlers_, line) + "\n");
}

std::string control_request(const std::string& path, const std::string& command, double timeout_s) {
  const int fd = connect_to(path);
  if (fd < 0) throw file_error(path, std::string("no hisc-capture answers on this control socket (") +
                                         std::strerror(errno) + ")");
  send_all(fd, command + "\n");
  std::string answer;
  const bool ok = read_line(fd, answer, 1 << 24, int(timeout_s * 1000));
  close(fd);
  if (!ok || answer.empty()) throw file_error(path, "the daemon did not answer");
  return answer;
}

}  // namespace hisc::capture
