// Runs the real `heli` executable as child processes for the end-to-end tests.
#pragma once

#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <optional>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace heli::test {

// Tests run in parallel, each on a DDS domain of its own. A test process that claims a domain
// another running test holds in the same network namespace fails at once, naming it, instead of
// cross-talking with it. The claim is an abstract Unix socket: per network namespace, like DDS
// traffic (isolated.sh gives each test its own as root), and released when the process exits.
inline int claim_domain(int domain) {
  static std::set<int> held;
  if (held.count(domain) > 0) return domain;
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  const std::string name = "heli-test-domain-" + std::to_string(domain);
  name.copy(address.sun_path + 1, sizeof address.sun_path - 2);  // sun_path[0] = 0: abstract
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw std::runtime_error("cannot claim DDS domain " + std::to_string(domain) + ": socket: " + std::strerror(errno));
  if (::bind(fd, reinterpret_cast<sockaddr*>(&address), socklen_t(sizeof(sa_family_t) + 1 + name.size())) != 0) {
    const int error = errno;
    ::close(fd);
    throw std::runtime_error("DDS domain " + std::to_string(domain) + " is held by another test running now (" +
                             std::strerror(error) + "): give each test a domain of its own");
  }
  held.insert(domain);
  return domain;
}

class Process {
 public:
  // Starts HELI_EXECUTABLE with args; stdout and stderr go to files in `log_dir`.
  Process(const std::vector<std::string>& args, const std::string& log_dir, const std::string& name)
      : out_(log_dir + "/" + name + ".out"), err_(log_dir + "/" + name + ".err") {
    std::vector<char*> argv;
    std::string exe = HELI_EXECUTABLE;
    argv.push_back(exe.data());
    std::vector<std::string> copy = args;
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = fork();
    if (pid_ == 0) {
      if (!freopen(out_.c_str(), "w", stdout) || !freopen(err_.c_str(), "w", stderr)) _exit(126);
      execv(exe.c_str(), argv.data());
      _exit(127);
    }
  }
  ~Process() {
    if (!exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &status_, 0);
    }
  }

  // Waits up to timeout_s; returns false if it is still running.
  bool wait(double timeout_s) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (!exited_) {
      if (waitpid(pid_, &status_, WNOHANG) == pid_) {
        exited_ = true;
        break;
      }
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }
  void signal(int sig) { kill(pid_, sig); }
  pid_t pid() const { return pid_; }
  int exit_code() const { return WIFEXITED(status_) ? WEXITSTATUS(status_) : -WTERMSIG(status_); }
  std::string out() const { return slurp(out_); }
  std::string err() const { return slurp(err_); }

  static std::string slurp(const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

 private:
  std::string out_, err_;
  pid_t pid_ = -1;
  int status_ = 0;
  bool exited_ = false;
};

// A fresh folder for one test, and a config file on a domain of its own (tests run in parallel).
// When `text` first appears in a process's log (stderr, polled; steady-clock s), or nothing
// after `timeout_s`. Tests time their faults from what a node says, not from a fixed sleep: on a
// busy machine start-up takes seconds.
inline std::optional<double> when_logged(const Process& p, const std::string& text, double timeout_s) {
  const auto now = [] { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); };
  const double deadline = now() + timeout_s;
  while (now() < deadline) {
    if (p.err().find(text) != std::string::npos) return now();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return std::nullopt;
}

inline std::string make_test_dir(const std::string& name) {
  const std::string dir = std::filesystem::temp_directory_path().string() + "/heli-test-" + name + "-" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

inline std::string write_file(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

}  // namespace heli::test
