// spawn() (app/src/spawn.cpp), the fork and exec of heli sim's nodes and heli tune's runs: the
// child's output, its exit code when the exec fails, the descriptors and signal dispositions it
// gets, its session, and its SIGTERM when the parent dies.
#include "spawn.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "child_process.hpp"
#include "process_support.hpp"

namespace heli {
namespace {

std::string temp_file(const std::string& name) {
  const std::string dir = test::make_test_dir("spawn");
  return dir + "/" + name;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

int open_output(const std::string& path) { return ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644); }

// Runs `script` under /bin/sh with its output to `path`; its exit code, or -1.
int run_shell(const std::string& script, const std::string& path, const ChildSetup& setup = {}) {
  ChildSetup with_output = setup;
  with_output.output = open_output(path);
  const pid_t pid = spawn("/bin/sh", {"-c", script}, with_output);
  ::close(with_output.output);
  int status = 0;
  if (pid < 0 || waitpid(pid, &status, 0) != pid || !WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

// A signal's bit in a /proc/PID/status mask line ("SigIgn:\t0000000000000005").
bool in_mask(const std::string& status_line, int sig) {
  const unsigned long long mask = std::strtoull(status_line.c_str() + status_line.find('\t') + 1, nullptr, 16);
  return (mask >> (sig - 1)) & 1;
}

TEST(Spawn, TheChildsStdoutAndStderrGoToTheOutputAndItsExitCodeComesBack) {
  const std::string out = temp_file("out.txt");
  EXPECT_EQ(run_shell("echo out; echo err >&2; exit 3", out), 3);
  EXPECT_EQ(slurp(out), "out\nerr\n");
}

TEST(Spawn, AFailedExecExitsWith127) {
  const pid_t pid = spawn("/nonexistent/heli", {"sim"}, {});
  ASSERT_GT(pid, 0);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 127);
}

// Fast DDS opens its sockets without close-on-exec: a child must not inherit them.
TEST(Spawn, TheChildKeepsNoDescriptorButStdinStdoutAndStderr) {
  int pipe_ends[2];
  ASSERT_EQ(pipe(pipe_ends), 0);  // without O_CLOEXEC, as Fast DDS's sockets
  const std::string out = temp_file("fds.txt");
  const std::string script = "for fd in " + std::to_string(pipe_ends[0]) + " " + std::to_string(pipe_ends[1]) +
                             "; do if [ -e /proc/$$/fd/$fd ]; then echo open $fd; fi; done; echo done";
  EXPECT_EQ(run_shell(script, out), 0);
  EXPECT_EQ(slurp(out), "done\n");
  ::close(pipe_ends[0]);
  ::close(pipe_ends[1]);
}

// A parent with its stdout closed hands its output descriptor over as 1: it stays open.
TEST(Spawn, AnOutputThatIsAlreadyStdoutStaysOpenAcrossTheExec) {
  const std::string out = temp_file("stdout.txt");
  ASSERT_TRUE(test::in_child([&] {
    ::close(STDOUT_FILENO);
    const int fd = open_output(out);
    if (fd != STDOUT_FILENO) return false;
    const pid_t pid = spawn("/bin/sh", {"-c", "echo kept"}, {std::nullopt, fd});
    int status = 0;
    return pid > 0 && waitpid(pid, &status, 0) == pid && WIFEXITED(status) && WEXITSTATUS(status) == 0;
  }));
  EXPECT_EQ(slurp(out), "kept\n");
}

// A caught signal is reset to its default (the parent's handler must not run in the child); an
// ignored one stays ignored, as nohup set it.
TEST(Spawn, IgnoredSignalsStayIgnoredAndCaughtOnesAreReset) {
  const std::string out = temp_file("signals.txt");
  ASSERT_TRUE(test::in_child([&] {
    std::signal(SIGHUP, SIG_IGN);
    std::signal(SIGTERM, [](int) {});
    std::signal(SIGINT, [](int) {});
    // exec: grep reads its own state, what the shell got (a shell that forks blocks every signal
    // until the fork returns, so its own mask, read by a child, may be all blocked).
    return run_shell("exec grep -E '^Sig(Ign|Blk):' /proc/self/status", out) == 0;
  }));
  std::istringstream lines(slurp(out));
  std::string blocked, ignored;
  std::getline(lines, blocked);
  std::getline(lines, ignored);
  ASSERT_EQ(ignored.rfind("SigIgn:", 0), 0u) << slurp(out);
  EXPECT_TRUE(in_mask(ignored, SIGHUP)) << ignored;
  EXPECT_FALSE(in_mask(ignored, SIGTERM)) << ignored;
  EXPECT_FALSE(in_mask(ignored, SIGINT)) << ignored;
  EXPECT_FALSE(in_mask(blocked, SIGTERM)) << blocked << ": the mask is not restored";
}

TEST(Spawn, ASessionOfItsOwnOnlyWhenAsked) {
  const std::string out = temp_file("session.txt");
  // Field 6 of /proc/PID/stat is the session (the shell's comm, "(sh)", has no space).
  EXPECT_EQ(run_shell("cut -d' ' -f6 /proc/$$/stat; echo $$", out, {0, -1}), 0);
  std::istringstream own(slurp(out));
  pid_t sid = 0, pid = 0;
  own >> sid >> pid;
  EXPECT_EQ(sid, pid) << slurp(out);
  EXPECT_EQ(run_shell("cut -d' ' -f6 /proc/$$/stat", out), 0);
  EXPECT_EQ(std::stoi(slurp(out)), getsid(0));
}

// The parent dies (kill -9, the OOM killer): the child gets SIGTERM and can stop cleanly.
TEST(Spawn, AChildGetsSigtermWhenItsParentDies) {
  const std::string out = temp_file("orphan.txt");
  const pid_t parent = fork();
  if (parent == 0) {
    const int fd = open_output(out);
    spawn("/bin/sh", {"-c", "trap 'echo terminated; kill $!; exit 0' TERM; echo started; sleep 30 & wait"}, {std::nullopt, fd});
    for (int i = 0; i < 500 && slurp(out).find("started") == std::string::npos; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    _exit(0);
  }
  int status = 0;
  ASSERT_EQ(waitpid(parent, &status, 0), parent);
  for (int i = 0; i < 1000 && slurp(out).find("terminated") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(slurp(out), "started\nterminated\n");
}

}  // namespace
}  // namespace heli
